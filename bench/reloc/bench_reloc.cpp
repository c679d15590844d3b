// Relocalisation costs: BoW transform of 300 descriptors, a query against 1000 keyframes
// (targets: <= 1 ms each on this machine), and vocabulary training time.
//
// Descriptors are real ORB features from the recorded sequences in FLYVO_DATA_DIR (EuRoC and
// KITTI frames), so word frequencies are as skewed as in flight; the vocabulary is the
// shipped one.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <memory>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flyvo/reloc/keyframe_database.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/vocabulary.h"

namespace {

namespace fs = std::filesystem;
using namespace flyvo::reloc;

std::string dataDir() {
  const char* env = std::getenv("FLYVO_DATA_DIR");
  return env != nullptr && env[0] != '\0' ? std::string(env) : std::string(FLYVO_DEFAULT_DATA_DIR);
}

// Per image: 300 ORB descriptors (the keyframe budget the benchmark targets are stated for).
const std::vector<std::vector<OrbDescriptor>>& realDescriptors() {
  static const auto* sets = [] {
    auto* out = new std::vector<std::vector<OrbDescriptor>>();
    std::vector<fs::path> files;
    for (const char* sub : {"euroc_v1_01_easy_micro/mav0/cam0/data", "kitti_odometry_07_first160/image_0"}) {
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(fs::path(dataDir()) / sub, ec))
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
  for (int k = 0; k < keyframes; ++k) (void)(*db)->add(static_cast<KeyframeId>(k), k, bows[static_cast<std::size_t>(k) % n_db]);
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

}  // namespace

BENCHMARK_MAIN();
