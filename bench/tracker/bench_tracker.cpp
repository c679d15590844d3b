// Replays recorded synthetic sequences through the tracker and reports the per-frame cost.
//
// TrackerReplay: a rendered 752x480, 70 Hz sequence of a downward camera over textured ground,
// with ground-truth depth for new points (so no depth filter runs): tracking time per frame =
// pyramid + sparse alignment + reprojection/feature alignment + pose and structure refinement.
// Keyframe work (corner detection, seeding points) is mapping work and is reported apart. The
// frames are rendered once and cached under $TMPDIR (or /tmp), so the benchmark (and a
// callgrind run of it) spends its time in the tracker.
//
// SurveyReplay: flyvo-synth's survey flight (FLYVO_SURVEY_DIR, an EuRoC folder written by
// `flyvo-synth --scenario survey --seed 1 --out DIR`), monocular as flyvo-replay runs it: the
// two-view initialiser, then tracking with the depth filter on the tracker's thread. Frames are
// decoded outside the timed region. Reports tracking-only and with-depth-filter statistics,
// and the creep check: mean of the first and of the last 500 tracking frames.
//
//   bench_tracker --benchmark_counters_tabular=true
//   FLYVO_BENCH_STAGE_CSV=stages.csv bench_tracker   # per-frame stage times as CSV
//   scripts/callgrind-stages.sh bench                # instructions per stage and frame
//   scripts/callgrind-stages.sh creep DIR            # the same, first vs last 500 survey frames
//
// Under callgrind (started with --instr-atstart=no --collect-atstart=no), SurveyReplay
// collects only inside processFrame and only over the first 500 tracking frames and the last
// 500 frames of the sequence, dumping each window on its own ("first500", "last500").

#include <benchmark/benchmark.h>
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define FLYVO_HAVE_CALLGRIND 1
#endif
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "flyvo/frontend/tracker.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/initializer/initializer.h"
#include "ground_truth_depth.h"
#include "terrain_scene.h"
#include "thread_pin.h"

namespace flyvo::frontend {
namespace {

constexpr int kFrames = 300;
constexpr std::int64_t kDtNs = 14'285'714;  // 70 Hz

SE3 truePose(int k) {
  const double s = static_cast<double>(k);
  const Eigen::Vector3d p(0.012 * s, 0.25 * std::sin(0.02 * s), 2.5 + 0.15 * std::sin(0.013 * s));
  return testsupport::downwardPose(p, 0.05 * std::sin(0.05 * s), 0.04 * std::cos(0.037 * s), 0.2 * std::sin(0.01 * s));
}

class GroundTruthDepth : public testsupport::GroundPlaneDepth {
 public:
  explicit GroundTruthDepth(const CameraModel& cam) : GroundPlaneDepth(cam, truePose, kDtNs) {}
};

struct Sequence {
  CameraModel cam = testsupport::testCamera(752, 480);
  std::vector<Image8> frames;
};

const Sequence& sequence() {
  static Sequence* seq = [] {
    auto* s = new Sequence;
    const char* tmp = std::getenv("TMPDIR");
    const std::string path = std::string(tmp ? tmp : "/tmp") + "/flyvo_bench_tracker_v2_752x480x300.raw";
    const std::size_t frame_bytes = static_cast<std::size_t>(s->cam.width) * static_cast<std::size_t>(s->cam.height);
    s->frames.resize(kFrames);
    bool loaded = false;
    if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
      loaded = true;
      for (Image8& img : s->frames) {
        img.resize(s->cam.width, s->cam.height);
        loaded = loaded && std::fread(img.data(), 1, frame_bytes, f) == frame_bytes;
      }
      std::fclose(f);
    }
    if (!loaded) {
      std::fprintf(stderr, "bench_tracker: rendering %d frames (cached in %s)\n", kFrames, path.c_str());
      for (int k = 0; k < kFrames; ++k)
        testsupport::renderGround(s->cam, truePose(k), &s->frames[static_cast<std::size_t>(k)]);
      if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
        for (const Image8& img : s->frames) std::fwrite(img.data(), 1, frame_bytes, f);
        std::fclose(f);
      }
    }
    return s;
  }();
  return *seq;
}

TrackerConfig benchConfig() {
  TrackerConfig c;  // the defaults: 5 levels, alignment levels 4..1, 150 features, 30 px cells
  return c;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(
      std::min<double>(static_cast<double>(v.size() - 1), std::floor(q * static_cast<double>(v.size()))));
  return v[i];
}

// CPU time of this thread: unlike the tracker's wall-clock stage stamps it does not count the
// time the thread waits for a core, which on a shared machine dominates the tail.
double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

// Mean, p50, p99 and max of per-frame times, as benchmark counters named prefix_*.
void reportTimes(benchmark::State& state, const std::string& prefix, const std::vector<double>& ms) {
  double sum = 0.0;
  for (double x : ms) sum += x;
  state.counters[prefix + "_mean_ms"] = ms.empty() ? 0.0 : sum / static_cast<double>(ms.size());
  state.counters[prefix + "_p50_ms"] = percentile(ms, 0.5);
  state.counters[prefix + "_p99_ms"] = percentile(ms, 0.99);
  state.counters[prefix + "_max_ms"] = percentile(ms, 1.0);
}

double meanOf(std::vector<double>::const_iterator begin, std::vector<double>::const_iterator end) {
  double s = 0.0;
  for (auto it = begin; it != end; ++it) s += *it;
  return begin == end ? 0.0 : s / static_cast<double>(end - begin);
}

void TrackerReplay(benchmark::State& state) {
  testsupport::pinToOneCpu();
  const Sequence& seq = sequence();
  const GroundTruthDepth depth(seq.cam);
  std::vector<double> track_ms, pyr_ms, align_ms, reproj_ms, pose_ms, struct_ms, kf_ms, cpu_ms_nokf;
  double features = 0.0, attempts = 0.0, candidates = 0.0, align_iters = 0.0;
  double fail_warp = 0.0, fail_conv = 0.0, fail_photo = 0.0, fa_iters = 0.0;
  int tracked = 0, frames = 0, keyframes = 0;
  double sq_err = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    Tracker tracker;
    if (Status s = tracker.configure(benchConfig(), seq.cam); !s) {
      state.SkipWithError(s.toString().c_str());
      return;
    }
    tracker.setDepthSource(&depth);
    cpu_ms_nokf.clear();
    track_ms.clear();
    pyr_ms.clear();
    align_ms.clear();
    reproj_ms.clear();
    pose_ms.clear();
    struct_ms.clear();
    kf_ms.clear();
    features = attempts = candidates = align_iters = 0.0;
    fail_warp = fail_conv = fail_photo = fa_iters = 0.0;
    tracked = frames = keyframes = 0;
    sq_err = 0.0;
    state.ResumeTiming();
    const SE3 T_w0_inv = truePose(0).inverse();
    for (int k = 0; k < kFrames; ++k) {
      const double cpu0 = threadCpuMs();
      const FrameResult r =
          tracker.processFrame(std::as_const(seq.frames[static_cast<std::size_t>(k)]).view(), k * kDtNs);
      const double cpu_ms = threadCpuMs() - cpu0;
      ++frames;
      if (k == 0) continue;  // the bootstrap frame is not a tracking frame
      if (!r.is_keyframe) cpu_ms_nokf.push_back(cpu_ms);
      if (r.pose_valid) ++tracked;
      keyframes += r.is_keyframe ? 1 : 0;
      const StageTimesNs& t = r.times;
      const double track = static_cast<double>(t.pyramid + t.sparse_align + t.reproject + t.pose + t.structure);
      track_ms.push_back(track * 1e-6);
      pyr_ms.push_back(static_cast<double>(t.pyramid) * 1e-6);
      align_ms.push_back(static_cast<double>(t.sparse_align) * 1e-6);
      reproj_ms.push_back(static_cast<double>(t.reproject) * 1e-6);
      pose_ms.push_back(static_cast<double>(t.pose) * 1e-6);
      struct_ms.push_back(static_cast<double>(t.structure) * 1e-6);
      if (r.is_keyframe) kf_ms.push_back(static_cast<double>(t.keyframe) * 1e-6);
      features += r.n_inliers;
      attempts += r.reproject.attempts;
      candidates += r.reproject.candidates;
      align_iters += r.align.iterations;
      fail_warp += r.reproject.fail_warp;
      fail_conv += r.reproject.fail_converge;
      fail_photo += r.reproject.fail_photo;
      fa_iters += r.reproject.align_iterations;
      const Eigen::Vector3d truth = (T_w0_inv * truePose(k)).translation();
      sq_err += (r.T_w_c.translation() - truth).squaredNorm();
    }
  }
  auto mean = [](const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / static_cast<double>(v.size());
  };
  const double n = static_cast<double>(track_ms.size());
  reportTimes(state, "track", track_ms);
  reportTimes(state, "cpu_track", cpu_ms_nokf);  // processFrame CPU time on frames that are not keyframes
  state.counters["pyramid_ms"] = mean(pyr_ms);
  state.counters["sparse_align_ms"] = mean(align_ms);
  state.counters["reproject_ms"] = mean(reproj_ms);
  state.counters["pose_ms"] = mean(pose_ms);
  state.counters["structure_ms"] = mean(struct_ms);
  state.counters["keyframe_ms"] = mean(kf_ms);
  state.counters["keyframes"] = keyframes;
  state.counters["features"] = n > 0 ? features / n : 0.0;
  state.counters["attempts"] = n > 0 ? attempts / n : 0.0;
  state.counters["candidates"] = n > 0 ? candidates / n : 0.0;
  state.counters["sa_iters"] = n > 0 ? align_iters / n : 0.0;
  state.counters["fail_warp"] = n > 0 ? fail_warp / n : 0.0;
  state.counters["fail_conv"] = n > 0 ? fail_conv / n : 0.0;
  state.counters["fail_photo"] = n > 0 ? fail_photo / n : 0.0;
  state.counters["fa_iters"] = n > 0 ? fa_iters / n : 0.0;
  state.counters["tracked_pct"] = n > 0 ? 100.0 * tracked / n : 0.0;
  state.counters["rmse_m"] = n > 0 ? std::sqrt(sq_err / n) : 0.0;
  // First and last 100 tracking frames: the time per frame must not creep.
  if (track_ms.size() >= 200) {
    state.counters["first100_ms"] = mean(std::vector<double>(track_ms.begin(), track_ms.begin() + 100));
    state.counters["last100_ms"] = mean(std::vector<double>(track_ms.end() - 100, track_ms.end()));
  }
  if (const char* csv = std::getenv("FLYVO_BENCH_STAGE_CSV")) {
    if (std::FILE* f = std::fopen(csv, "w")) {
      std::fprintf(f, "frame,pyramid_ms,sparse_align_ms,reproject_ms,pose_ms,structure_ms,track_ms\n");
      for (std::size_t i = 0; i < track_ms.size(); ++i) {
        std::fprintf(f, "%zu,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f\n", i + 1, pyr_ms[i], align_ms[i], reproj_ms[i], pose_ms[i],
                     struct_ms[i], track_ms[i]);
      }
      std::fclose(f);
    }
  }
}
// Callgrind collection over two windows of frames (a no-op outside callgrind): the first
// window's costs are dumped as "first500" when it ends, the second's as "last500".
class CallgrindWindows {
 public:
  void beforeFrame(bool in_first, bool in_last) {
#if defined(FLYVO_HAVE_CALLGRIND)
    const int window = in_first ? 1 : in_last ? 2 : 0;
    if (window != window_) {
      close();
      if (window != 0) CALLGRIND_START_INSTRUMENTATION;
      window_ = window;
    }
    if (window_ != 0) CALLGRIND_TOGGLE_COLLECT;
#else
    (void)in_first;
    (void)in_last;
#endif
  }
  void afterFrame() {
#if defined(FLYVO_HAVE_CALLGRIND)
    if (window_ != 0) CALLGRIND_TOGGLE_COLLECT;
#endif
  }
  void finish() {
    close();
    window_ = 0;
  }

 private:
  void close() {
#if defined(FLYVO_HAVE_CALLGRIND)
    if (window_ == 0) return;
    CALLGRIND_DUMP_STATS_AT(window_ == 1 ? "first500" : "last500");
    CALLGRIND_STOP_INSTRUMENTATION;
#endif
  }
  int window_ = 0;
};

void SurveyReplay(benchmark::State& state) {
  testsupport::pinToOneCpu();
  const char* dir = std::getenv("FLYVO_SURVEY_DIR");
  if (dir == nullptr || dir[0] == '\0') {
    state.SkipWithError("set FLYVO_SURVEY_DIR to a folder from flyvo-synth --scenario survey --seed 1 --out DIR");
    return;
  }
  Result<hal::Dataset> dataset = hal::openDataset(dir);
  if (!dataset) {
    state.SkipWithError((std::string(dir) + ": " + dataset.status().toString()).c_str());
    return;
  }
  const CameraModel cam = dataset->camera;
  constexpr std::size_t kCreepWindow = 500;
  std::vector<double> track_ms, with_df_ms, total_ms, cpu_df_ms;
  // What a frame works on, per tracking frame: the creep check compares these over time.
  std::vector<double> n_candidates, n_attempts, n_points, n_keyframes, n_seeds;
  const std::size_t n_frames = dataset->frames.size();
  CallgrindWindows windows;
  int tracked = 0, keyframes = 0, lost = 0;
  double features = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    Tracker tracker;
    if (Status s = tracker.configure(TrackerConfig{}, cam); !s) {
      state.SkipWithError(s.toString().c_str());
      return;
    }
    auto mapper = mapping::SyncMapperLink::create(TrackerConfig{}.mapperConfig(tracker.trackingCamera()),
                                                  tracker.trackingCamera());
    if (!mapper) {
      state.SkipWithError(mapper.status().toString().c_str());
      return;
    }
    tracker.setMapperLink(mapper->get());
    Result<initializer::Initializer> init = initializer::Initializer::create(initializer::InitializerConfig{}, cam);
    if (!init) {
      state.SkipWithError(init.status().toString().c_str());
      return;
    }
    Image8 img(cam.width, cam.height);
    std::vector<Eigen::Vector2f> init_px;
    std::vector<Eigen::Vector3d> init_pw;
    track_ms.clear();
    with_df_ms.clear();
    total_ms.clear();
    cpu_df_ms.clear();
    n_candidates.clear();
    n_attempts.clear();
    n_points.clear();
    n_keyframes.clear();
    n_seeds.clear();
    tracked = keyframes = lost = 0;
    features = 0.0;
    bool init_done = false;
    for (std::size_t i = 0; i < dataset->frames.size(); ++i) {
      const std::int64_t t_ns = dataset->frames[i].t_ns;
      if (Status s = hal::loadFrame(*dataset, i, &img); !s) {
        state.SkipWithError(s.toString().c_str());
        return;
      }
      state.ResumeTiming();
      const ImageView8 view = std::as_const(img).view();
      if (!init_done) {
        const initializer::InitStep step = init->addFrame(view, t_ns);
        if (step.state == initializer::InitState::kInitialised) {
          init_px.clear();
          init_pw.clear();
          for (const initializer::InitPoint& p : init->result().points) {
            init_px.push_back(p.px_cur.cast<float>());
            init_pw.push_back(p.p_ref);
          }
          if (tracker.initialiseFromPoints(view, t_ns, init->result().T_cur_ref.inverse(), init_px, init_pw)) {
            init_done = true;
          } else {
            init->reset();
          }
        }
      } else if (tracker.state() == TrackingState::kTracking) {
        windows.beforeFrame(track_ms.size() < kCreepWindow, i + kCreepWindow >= n_frames);
        const double cpu0 = threadCpuMs();
        const FrameResult r = tracker.processFrame(view, t_ns);
        const double cpu_ms = threadCpuMs() - cpu0;
        windows.afterFrame();
        n_candidates.push_back(r.reproject.candidates);
        n_attempts.push_back(r.reproject.attempts);
        n_points.push_back(tracker.map().numPoints());
        n_keyframes.push_back(tracker.map().numKeyframes());
        n_seeds.push_back(tracker.activeSeeds());
        const StageTimesNs& t = r.times;
        const double track =
            1e-6 * static_cast<double>(t.pyramid + t.sparse_align + t.reproject + t.pose + t.structure);
        tracked += r.pose_valid ? 1 : 0;
        lost += r.state == TrackingState::kLost ? 1 : 0;
        features += r.n_inliers;
        track_ms.push_back(track);
        total_ms.push_back(1e-6 * static_cast<double>(t.total));
        if (r.is_keyframe) {
          ++keyframes;
        } else {
          // On a frame that is not a keyframe, the stage after structure is the depth-filter
          // update plus the keyframe decision.
          with_df_ms.push_back(track + 1e-6 * static_cast<double>(t.keyframe));
          cpu_df_ms.push_back(cpu_ms);
        }
      }
      state.PauseTiming();
    }
    windows.finish();
    state.ResumeTiming();
  }
  reportTimes(state, "track", track_ms);
  reportTimes(state, "track_df", with_df_ms);
  reportTimes(state, "frame", total_ms);
  reportTimes(state, "cpu_track_df", cpu_df_ms);  // processFrame CPU time, frames that are not keyframes
  state.counters["tracking_frames"] = static_cast<double>(track_ms.size());
  state.counters["tracked"] = tracked;
  state.counters["lost"] = lost;
  state.counters["keyframes"] = keyframes;
  state.counters["features"] = track_ms.empty() ? 0.0 : features / static_cast<double>(track_ms.size());
  if (track_ms.size() >= 2 * kCreepWindow) {
    const auto first = static_cast<std::ptrdiff_t>(kCreepWindow);
    state.counters["first500_track_ms"] = meanOf(track_ms.begin(), track_ms.begin() + first);
    state.counters["last500_track_ms"] = meanOf(track_ms.end() - first, track_ms.end());
    state.counters["first500_frame_ms"] = meanOf(total_ms.begin(), total_ms.begin() + first);
    state.counters["last500_frame_ms"] = meanOf(total_ms.end() - first, total_ms.end());
    state.counters["first500_cpu_track_df_ms"] = meanOf(cpu_df_ms.begin(), cpu_df_ms.begin() + first);
    state.counters["last500_cpu_track_df_ms"] = meanOf(cpu_df_ms.end() - first, cpu_df_ms.end());
    const std::pair<const char*, const std::vector<double>*> counts[] = {{"candidates", &n_candidates},
                                                                         {"attempts", &n_attempts},
                                                                         {"map_points", &n_points},
                                                                         {"keyframes_held", &n_keyframes},
                                                                         {"seeds", &n_seeds}};
    for (const auto& [name, v] : counts) {
      state.counters[std::string("first500_") + name] = meanOf(v->begin(), v->begin() + first);
      state.counters[std::string("last500_") + name] = meanOf(v->end() - first, v->end());
    }
  }
}
BENCHMARK(SurveyReplay)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(TrackerReplay)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(TrackerReplay)->Unit(benchmark::kMillisecond)->Iterations(1)->Name("TrackerReplay/iterations:1");

}  // namespace
}  // namespace flyvo::frontend

BENCHMARK_MAIN();
