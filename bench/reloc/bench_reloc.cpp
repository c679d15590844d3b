// Relocalisation costs: BoW transform of 300 descriptors, a query against 1000 keyframes
// (targets: <= 1 ms each on this machine), vocabulary training time, and the relocaliser end
// to end (relocalise() against a 50-keyframe rendered map, and addKeyframe()).
//
// Descriptors are real ORB features from the recorded sequences in FLYVO_DATA_DIR (EuRoC and
// KITTI frames), so word frequencies are as skewed as in flight; the vocabulary is the
// shipped one.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "data.h"
#include "flyvo/reloc/keyframe_database.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/relocaliser.h"
#include "flyvo/reloc/vocabulary.h"
#include "reloc_map_util.h"

namespace {

namespace fs = std::filesystem;
using namespace flyvo::reloc;
using flyvo::testsupport::dataDir;

// Per image: 300 ORB descriptors (the keyframe budget the benchmark targets are stated for).
const std::vector<std::vector<OrbDescriptor>>& realDescriptors() {
  static const auto* sets = [] {
    auto* out = new std::vector<std::vector<OrbDescriptor>>();
    std::vector<fs::path> files;
    for (const char* sub : {"euroc_v1_01_easy_micro/mav0/cam0/data", "kitti_odometry_07_first160/image_0"}) {
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(dataDir() / sub, ec))
        if (e.path().extension() == ".png") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    std::unique_ptr<OrbExtractor> ex;
    OrbFeatures feats(300);
    for (const fs::path& p : files) {
      const cv::Mat img = cv::imread(p.string(), cv::IMREAD_GRAYSCALE);
      if (img.empty()) continue;
      if (!ex || ex->config().width != img.cols || ex->config().height != img.rows) {
        OrbExtractorConfig c;
        c.max_features = 300;
        c.width = img.cols;
        c.height = img.rows;
        auto e = OrbExtractor::create(c);
        if (!e) continue;
        ex = std::move(*e);
      }
      const flyvo::ImageView8 v{img.ptr<std::uint8_t>(), img.cols, img.rows, static_cast<std::ptrdiff_t>(img.step[0])};
      if (ex->extract(v, {}, &feats) && feats.size() == 300) out->push_back(feats.descriptors);
    }
    return out;
  }();
  return *sets;
}

const Vocabulary* shipped() {
  static const Vocabulary* voc = [] {
    auto v = Vocabulary::load(FLYVO_VOCAB_FILE);
    return v ? new Vocabulary(std::move(*v)) : nullptr;
  }();
  return voc;
}

void BM_Transform300(benchmark::State& state) {
  const Vocabulary* voc = shipped();
  const auto& sets = realDescriptors();
  if (voc == nullptr || sets.empty()) {
    state.SkipWithError("no vocabulary or no images (FLYVO_DATA_DIR)");
    return;
  }
  BowVector bow(300);
  FeatureVector fv(300);
  const bool direct = state.range(0) != 0;
  std::size_t i = 0;
  for (auto _ : state) {
    const flyvo::Status s = voc->transform(sets[i % sets.size()], &bow, direct ? &fv : nullptr, 2);
    benchmark::DoNotOptimize(s.isOk());
    benchmark::DoNotOptimize(bow.size());
    ++i;
  }
  state.SetLabel(direct ? "with direct index" : "BoW only");
}
BENCHMARK(BM_Transform300)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_Query1000(benchmark::State& state) {
  const Vocabulary* voc = shipped();
  const auto& sets = realDescriptors();
  if (voc == nullptr || sets.size() < 10) {
    state.SkipWithError("no vocabulary or no images (FLYVO_DATA_DIR)");
    return;
  }
  // 1000 keyframes cycling through the real images' BoW vectors (each real image appears
  // about 4 times, which makes posting lists longer than in a real map: pessimistic); queries
  // are the last 5 images, never added.
  const int keyframes = static_cast<int>(state.range(0));
  const std::size_t n_db = sets.size() - 5;
  std::vector<BowVector> bows;
  for (const auto& d : sets) {
    BowVector b(300);
    (void)voc->transform(d, &b);
    bows.push_back(std::move(b));
  }
  KeyframeDatabaseConfig c;
  c.word_count = voc->words();
  c.max_keyframes = keyframes;
  c.max_postings = keyframes * 300;
  auto db = KeyframeDatabase::create(c);
  if (!db) {
    state.SkipWithError("database");
    return;
  }
  for (int k = 0; k < keyframes; ++k)
    (void)(*db)->add(static_cast<KeyframeId>(k), k, bows[static_cast<std::size_t>(k) % n_db]);
  std::array<QueryResult, 10> out{};
  std::size_t q = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize((*db)->query(bows[n_db + q % 5], QueryParams{}, out));
    ++q;
  }
  state.counters["keyframes"] = static_cast<double>((*db)->size());
}
BENCHMARK(BM_Query1000)->Arg(1000)->Arg(300)->Unit(benchmark::kMicrosecond);

void BM_TrainVocabulary(benchmark::State& state) {
  const auto& sets = realDescriptors();
  if (sets.empty()) {
    state.SkipWithError("no images (FLYVO_DATA_DIR)");
    return;
  }
  std::vector<OrbDescriptor> all;
  std::vector<std::uint32_t> offsets{0};
  for (const auto& d : sets) {
    all.insert(all.end(), d.begin(), d.end());
    offsets.push_back(static_cast<std::uint32_t>(all.size()));
  }
  VocabularyTrainConfig c;
  c.k = 10;
  c.levels = static_cast<int>(state.range(0));
  int words = 0;
  for (auto _ : state) {
    auto v = Vocabulary::train(all, offsets, c);
    words = v ? v->words() : 0;
  }
  state.counters["descriptors"] = static_cast<double>(all.size());
  state.counters["words"] = words;
}
BENCHMARK(BM_TrainVocabulary)->Arg(4)->Arg(5)->Iterations(1)->Unit(benchmark::kSecond);

// The relocaliser's workload: 50 keyframes every 0.6 s over the first lap of the rendered
// `revisit` flight (300 map points each, exact depth), and 10 kidnapped queries from the
// second lap. Rendered once, on first use.
struct RelocScene {
  flyvo::CameraModel camera = testing::pinholeCamera();
  std::vector<testing::RenderedKeyframe> keyframes;
  std::vector<flyvo::Image8> queries;
};

const RelocScene* relocScene() {
  static const RelocScene* scene = []() -> const RelocScene* {
    auto* s = new RelocScene();
    auto world = testing::World::make(21, s->camera);
    if (!world) return nullptr;
    const flyvo::synth::Scenario revisit(flyvo::synth::ScenarioKind::kRevisit);
    for (int i = 0; i < 50; ++i) {
      testing::RenderedKeyframe kf;
      if (!world->keyframe(0.6 * i, revisit.T_w_c(0.6 * i), 300, &kf)) return nullptr;
      s->keyframes.push_back(std::move(kf));
    }
    for (int i = 0; i < 10; ++i) {
      flyvo::ImageView8 v;
      if (!world->render(revisit.T_w_c(30.37 + 2.9 * i), &v)) return nullptr;
      flyvo::Image8 copy(v.width, v.height);
      std::copy(v.data, v.data + static_cast<std::ptrdiff_t>(v.width) * v.height, copy.data());
      s->queries.push_back(std::move(copy));
    }
    return s;
  }();
  return scene;
}

std::unique_ptr<Relocaliser> makeRelocaliser(const RelocScene& scene, int max_keyframes) {
  RelocaliserConfig c;
  c.max_keyframes = max_keyframes;
  auto r = Relocaliser::create(c, *shipped(), scene.camera);
  return r ? std::move(*r) : nullptr;
}

// This thread's CPU time (ms): on a shared machine wall time mostly measures the neighbours.
double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

// CPU-time percentiles over the timed iterations, as counters (ms).
void reportPercentiles(benchmark::State& state, std::vector<double>& ms) {
  if (ms.empty()) return;
  std::sort(ms.begin(), ms.end());
  auto at = [&](double q) { return ms[static_cast<std::size_t>(q * static_cast<double>(ms.size() - 1))]; };
  state.counters["p50_ms"] = at(0.5);
  state.counters["p99_ms"] = at(0.99);
  state.counters["max_ms"] = ms.back();
}

// The scene and a 50-slot relocaliser, or nullptr after marking the benchmark skipped.
// OpenCV runs on the calling thread only (cv::setNumThreads(0)): otherwise part of RANSAC's
// work would run on its pool, out of this thread's CPU time.
std::unique_ptr<Relocaliser> setUp(benchmark::State& state, const RelocScene** scene) {
  cv::setNumThreads(0);
  *scene = shipped() != nullptr ? relocScene() : nullptr;
  auto reloc = *scene != nullptr ? makeRelocaliser(**scene, 50) : nullptr;
  if (!reloc) state.SkipWithError("no vocabulary, or the scene did not render");
  return reloc;
}

void BM_Relocalise50(benchmark::State& state) {
  const RelocScene* scene = nullptr;
  auto reloc = setUp(state, &scene);
  if (!reloc) return;
  for (std::size_t i = 0; i < scene->keyframes.size(); ++i) {
    const auto& kf = scene->keyframes[i];
    if (const flyvo::Status s =
            reloc->addKeyframe(static_cast<std::int64_t>(i), kf.image.view(), kf.T_w_c, kf.px, kf.p_w);
        !s) {
      state.SkipWithError(s.message().c_str());
      return;
    }
  }
  std::vector<double> ms;
  int successes = 0, calls = 0;
  std::size_t q = 0;
  for (auto _ : state) {
    const double t0 = threadCpuMs();
    const RelocResult r = reloc->relocalise(scene->queries[q++ % scene->queries.size()].view());
    ms.push_back(threadCpuMs() - t0);
    successes += r.success;
    ++calls;
  }
  reportPercentiles(state, ms);
  state.counters["keyframes"] = reloc->size();
  state.counters["success_rate"] = calls > 0 ? static_cast<double>(successes) / calls : 0.0;
}
BENCHMARK(BM_Relocalise50)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_AddKeyframe(benchmark::State& state) {
  // 50 slots, so from the 51st add on every add also evicts the oldest keyframe.
  const RelocScene* scene = nullptr;
  auto reloc = setUp(state, &scene);
  if (!reloc) return;
  std::vector<double> ms;
  std::int64_t id = 0;
  for (auto _ : state) {
    const auto& kf = scene->keyframes[static_cast<std::size_t>(id) % scene->keyframes.size()];
    const double t0 = threadCpuMs();
    const flyvo::Status s = reloc->addKeyframe(id++, kf.image.view(), kf.T_w_c, kf.px, kf.p_w);
    ms.push_back(threadCpuMs() - t0);
    if (!s) {
      state.SkipWithError(s.message().c_str());
      return;
    }
  }
  reportPercentiles(state, ms);
}
BENCHMARK(BM_AddKeyframe)->Unit(benchmark::kMillisecond)->MinTime(1.0);

}  // namespace

BENCHMARK_MAIN();
