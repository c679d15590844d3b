// The real-time pipeline on rendered survey frames: threaded vs sequential, drain on stop, a
// camera that vanishes, fixed memory (per-thread allocation counts) and flat resident memory
// over a long flight.

#include <fcntl.h>
#include <linux/capability.h>
#include <sched.h>
#include <sys/file.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string_view>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "alloc_counter.h"
#include "flyvo/eval/eval.h"
#include "flyvo/hal/paced_camera.h"
#include "flyvo/mapping/mapper.h"
#include "flyvo/output/pose_sinks.h"
#include "flyvo/pipeline/pipeline.h"
#include "flyvo/synth/synth.h"
#include "frame_cache.h"
#include "hang_guard.h"
#include "mavlink_decoder_client.h"
#include "memory_camera.h"

namespace flyvo::pipeline {
namespace {

using output::PoseMsg;
using output::PoseSink;
using testsupport::MemoryCamera;

constexpr double kRateHz = 70.0;
constexpr std::int64_t kT0Ns = 1'000'000'000;
#if defined(FLYVO_UNDER_EMULATION)
constexpr bool kUnderEmulation = true;
#else
constexpr bool kUnderEmulation = false;
#endif
#if defined(FLYVO_SANITIZED)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
// The flight tests fly kFlown frames: 6 s of the survey, initialisation (~frame 80) and 5 s of
// tracking. Under qemu, where a frame takes some 1.3 CPU-s to render, only the first 4 s are
// rendered and the camera flies them back (MemoryCamera's ping-pong): the same checks, over a
// turn and ground already mapped, for a third less rendering.
constexpr int kFlown = 420;
constexpr int kRendered = kUnderEmulation ? 280 : kFlown;

// The survey's first seconds, rendered once for every test of this binary.
struct Flight {
  CameraModel cam;
  synth::Scenario scenario{synth::ScenarioKind::kSurvey};
  std::vector<Image8> frames;
};

void renderFlight(Flight* fl) {
  synth::TerrainConfig tc;
  tc.seed = 1;
  auto terrain = synth::Terrain::generate(tc);
  EXPECT_TRUE(terrain) << terrain.status().toString();
  auto renderer = synth::Renderer::create(**terrain, fl->cam);
  EXPECT_TRUE(renderer) << renderer.status().toString();
  auto render = [&](int begin, int end) {
    for (int k = begin; k < end; ++k) {
      const double t_s = static_cast<double>(k) / kRateHz;
      (void)(*renderer)->render(fl->scenario.T_w_c(t_s), synth::FrameParams{},
                                fl->frames[static_cast<std::size_t>(k)].view());
    }
  };
  std::thread half([&] { render(kRendered / 2, kRendered); });
  render(0, kRendered / 2);
  half.join();
}

// The render is most of this binary's cost: some 20 CPU-s in each of its processes natively
// and 10 CPU minutes under qemu. The processes share one (tests/support/frame_cache.h).
bool readOrRenderCachedFlight(Flight* fl) {
  return testsupport::readOrRenderFrames(std::filesystem::path(FLYVO_TEST_WORK_DIR) / "pipeline_flight", &fl->frames,
                                         [fl] { renderFlight(fl); });
}

const Flight& flight() {
  static const Flight* f = [] {
    auto* fl = new Flight();
    fl->cam = synth::defaultCamera();
    fl->frames.assign(kRendered, Image8(fl->cam.width, fl->cam.height));
    if (!readOrRenderCachedFlight(fl)) renderFlight(fl);
    return fl;
  }();
  return *f;
}

// Ground truth of the k-th delivered frame of a ping-pong replay.
SE3 truth(std::int64_t k) {
  const std::size_t i = MemoryCamera::pingPong(k, flight().frames.size());
  return flight().scenario.T_w_c(static_cast<double>(i) / kRateHz);
}

struct Recorded {
  std::vector<PoseMsg> poses;
};

class RecordingSink final : public PoseSink {
 public:
  explicit RecordingSink(std::size_t capacity) { poses_.reserve(capacity); }
  void onPose(const PoseMsg& pose) override {
    if (poses_.size() < poses_.capacity()) poses_.push_back(pose);
    ++count_;
  }
  void flush() override { ++flushes_; }
  const std::vector<PoseMsg>& poses() const { return poses_; }
  std::uint64_t count() const { return count_; }
  int flushes() const { return flushes_; }

 private:
  std::vector<PoseMsg> poses_;
  std::uint64_t count_ = 0;
  int flushes_ = 0;
};

PipelineConfig baseConfig(bool threaded) {
  PipelineConfig c;
  c.threaded = threaded;
  c.lossless = true;
  c.odometry.lost_reinit_frames = 0;  // a loss must show, not be papered over
  return c;
}

std::vector<PoseMsg> run(const PipelineConfig& config, std::int64_t frames, PipelineCounters* counters_out = nullptr) {
  MemoryCamera camera(&flight().frames, frames, kRateHz, kT0Ns);
  auto p = Pipeline::create(config, camera, flight().cam);
  EXPECT_TRUE(p) << p.status().toString();
  if (!p) return {};
  RecordingSink sink(static_cast<std::size_t>(frames) + 8);
  (*p)->addSink(&sink);
  EXPECT_TRUE((*p)->start());
  EXPECT_TRUE((*p)->wait());
  if (counters_out != nullptr) {
    counters_out->frames_captured = (*p)->counters().frames_captured.load();
    counters_out->frames_processed = (*p)->counters().frames_processed.load();
    counters_out->frames_tracked = (*p)->counters().frames_tracked.load();
    counters_out->poses_dropped = (*p)->counters().poses_dropped.load();
  }
  return sink.poses();
}

// Sim(3) ATE of the valid poses against the rendered flight's truth; also the path length.
eval::Metrics score(const std::vector<PoseMsg>& poses) {
  Trajectory est, gt;
  for (const PoseMsg& m : poses) {
    if (!m.pose_valid) continue;
    est.push_back(StampedPose{m.t_ns, m.T_w_c()});
  }
  for (std::int64_t k = 0; k < kFlown; ++k) {
    gt.push_back(StampedPose{kT0Ns + k * static_cast<std::int64_t>(1e9 / kRateHz), truth(k)});
  }
  eval::EvalOptions opt;
  opt.alignment.mode = eval::AlignMode::kSim3;
  auto m = eval::evaluate(est, gt, opt);
  EXPECT_TRUE(m) << m.status().toString();
  return m ? *m : eval::Metrics{};
}

TEST(Pipeline, SequentialIsDeterministic) {
  const std::vector<PoseMsg> a = run(baseConfig(false), kFlown);
  const std::vector<PoseMsg> b = run(baseConfig(false), kFlown);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 300u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].pose_valid, b[i].pose_valid) << i;
    for (int j = 0; j < 3; ++j) ASSERT_EQ(a[i].p_w_c[j], b[i].p_w_c[j]) << "pose " << i;
    for (int j = 0; j < 4; ++j) ASSERT_EQ(a[i].q_w_c[j], b[i].q_w_c[j]) << "pose " << i;
  }
}

TEST(Pipeline, ThreadedTracksLikeSequential) {
  PipelineCounters seq_counts, thr_counts;
  const std::vector<PoseMsg> seq = run(baseConfig(false), kFlown, &seq_counts);
  const std::vector<PoseMsg> thr = run(baseConfig(true), kFlown, &thr_counts);
  // Lossless: every frame reaches the tracker in both modes (+1 pose: the init reference).
  EXPECT_EQ(thr_counts.frames_processed.load(), static_cast<std::uint64_t>(kFlown));
  EXPECT_EQ(thr.size(), seq.size());
  auto valid = [](const std::vector<PoseMsg>& v) {
    return std::count_if(v.begin(), v.end(), [](const PoseMsg& m) { return m.pose_valid; });
  };
  const long n_seq = valid(seq), n_thr = valid(thr);
  std::printf("valid poses: sequential %ld, threaded %ld of %d frames\n", n_seq, n_thr, kFlown);
  // "Tracked" counts the poses that went out, the initialiser's reference among them (a full
  // pose ring drops some on the way to the sink, counted apart).
  for (const auto& [counts, valid_poses] : {std::pair{&seq_counts, n_seq}, std::pair{&thr_counts, n_thr}}) {
    EXPECT_GE(counts->frames_tracked.load(), static_cast<std::uint64_t>(valid_poses));
    EXPECT_LE(counts->frames_tracked.load(), static_cast<std::uint64_t>(valid_poses) + counts->poses_dropped.load());
  }
  EXPECT_GE(n_thr, n_seq - 5);
  // The initialisation does not involve the mapper: both share the first map exactly, and
  // differ only by when converged points arrive. Both must be as accurate as the tracker is.
  const eval::Metrics ms = score(seq), mt = score(thr);
  std::printf("ATE sequential %.4f m, threaded %.4f m, path %.2f m\n", ms.ate_position_m.rmse, mt.ate_position_m.rmse,
              mt.path_length_m);
  EXPECT_LT(ms.ate_percent_of_path, 0.5);
  EXPECT_LT(mt.ate_percent_of_path, 0.5);
  double max_diff = 0.0;
  for (std::size_t i = 0; i < std::min(seq.size(), thr.size()); ++i) {
    if (!seq[i].pose_valid || !thr[i].pose_valid || seq[i].t_ns != thr[i].t_ns) continue;
    max_diff = std::max(max_diff, (seq[i].T_w_c().translation() - thr[i].T_w_c().translation()).norm());
  }
  // In map units (mean initial depth 1): a fraction of the scene depth, not a different flight.
  std::printf("max position difference threaded vs sequential: %.4f (map units)\n", max_diff);
  EXPECT_LT(max_diff, 0.05);
}

// Black frames go through the tracker but give no pose: none of them counts as tracked.
TEST(Pipeline, BlackFramesAreProcessedButNotTracked) {
  const std::vector<Image8> black(2, Image8(flight().cam.width, flight().cam.height));
  MemoryCamera camera(&black, 40, kRateHz, kT0Ns);
  for (const bool threaded : {false, true}) {
    auto p = Pipeline::create(baseConfig(threaded), camera, flight().cam);
    ASSERT_TRUE(p) << p.status().toString();
    RecordingSink sink(64);
    (*p)->addSink(&sink);
    ASSERT_TRUE((*p)->start());
    ASSERT_TRUE((*p)->wait());
    EXPECT_EQ((*p)->counters().frames_processed.load(), 40u) << "threaded " << threaded;
    EXPECT_EQ((*p)->counters().frames_tracked.load(), 0u) << "threaded " << threaded;
    EXPECT_EQ(std::count_if(sink.poses().begin(), sink.poses().end(), [](const PoseMsg& m) { return m.pose_valid; }),
              0);
  }
}

TEST(Pipeline, StopMidFlightDrainsEveryFrame) {
  PipelineConfig c = baseConfig(true);
  c.lossless = false;  // live behaviour: the newest frame wins
  MemoryCamera memory(&flight().frames, 100000, kRateHz, kT0Ns);
  hal::PacedCamera camera(memory, 2.0);
  auto p = Pipeline::create(c, camera, flight().cam);
  ASSERT_TRUE(p) << p.status().toString();
  struct StoppingSink final : PoseSink {
    Pipeline* pipeline = nullptr;
    std::uint64_t count = 0;
    int flushes = 0;
    void onPose(const PoseMsg&) override {
      if (++count == 150) pipeline->requestStop();
    }
    void flush() override { ++flushes; }
  } sink;
  sink.pipeline = p->get();
  (*p)->addSink(&sink);
  ASSERT_TRUE((*p)->start());
  ASSERT_TRUE((*p)->wait());
  const PipelineCounters& k = (*p)->counters();
  EXPECT_GE(sink.count, 150u);
  EXPECT_LT(k.frames_captured.load(), 100000u);
  // Nothing is lost silently: every captured frame was tracked or counted as dropped.
  EXPECT_EQ(k.frames_captured.load(),
            k.frames_processed.load() + k.frames_dropped_stale.load() + k.frames_dropped_no_slot.load());
  // Every tracked frame's pose reached the sink (plus the initialiser's reference, if any).
  EXPECT_GE(sink.count, k.frames_processed.load());
  EXPECT_LE(sink.count, k.frames_processed.load() + 1);
  EXPECT_EQ(k.poses_dropped.load(), 0u);
  EXPECT_GE(sink.flushes, 1);  // at least the final flush
}

TEST(Pipeline, VanishedCameraIsReportedAndPosesKept) {
  for (const bool threaded : {false, true}) {
    PipelineConfig c = baseConfig(threaded);
    MemoryCamera camera(&flight().frames, 100000, kRateHz, kT0Ns);
    camera.failAfter(120);
    auto p = Pipeline::create(c, camera, flight().cam);
    ASSERT_TRUE(p) << p.status().toString();
    RecordingSink sink(256);
    (*p)->addSink(&sink);
    const Status started = (*p)->start();
    const Status s = threaded ? (*p)->wait() : started;
    EXPECT_FALSE(s) << "threaded " << threaded;
    EXPECT_EQ(s.code(), Errc::kDisconnected);
    EXPECT_NE(s.message().find("unplugged after 120 frames"), std::string::npos) << s.toString();
    EXPECT_EQ((*p)->counters().frames_processed.load(), 120u);
    EXPECT_GE(sink.count(), 120u);
    EXPECT_EQ((*p)->counters().camera_errors.load(), 1u);
  }
}

TEST(Pipeline, BadConfigurationIsRefusedWithTheKey) {
  MemoryCamera camera(&flight().frames, 10, kRateHz, kT0Ns);
  PipelineConfig c = baseConfig(true);
  c.frame_slots = 1;
  auto p = Pipeline::create(c, camera, flight().cam);
  ASSERT_FALSE(p);
  EXPECT_NE(p.status().message().find("frame_slots"), std::string::npos) << p.status().toString();
  c = baseConfig(true);
  c.odometry.tracker.min_inliers = 2;
  p = Pipeline::create(c, camera, flight().cam);
  ASSERT_FALSE(p);
  EXPECT_NE(p.status().message().find("min_inliers"), std::string::npos) << p.status().toString();
  c = baseConfig(true);
  c.tracker_thread.fifo_priority = 120;
  p = Pipeline::create(c, camera, flight().cam);
  ASSERT_FALSE(p);
  EXPECT_NE(p.status().message().find("fifo_priority"), std::string::npos) << p.status().toString();
}

// Whoever builds the pipeline composes the mapper link: the places that can own a depth filter
// are the pipeline's threaded link and the odometry's inline one, and a run holds exactly one
// of them (the tracker only borrows the link).
TEST(Pipeline, OneDepthFilterPerRun) {
  const std::vector<Image8> no_frames;
  MemoryCamera camera(&no_frames, 0, kRateHz, kT0Ns);
  for (const bool threaded : {true, false}) {
    SCOPED_TRACE(threaded ? "threaded" : "sequential");
    auto p = Pipeline::create(baseConfig(threaded), camera, synth::defaultCamera());
    ASSERT_TRUE(p) << p.status().toString();
    const odometry::Odometry& odometry = (*p)->odometry();
    const mapping::MapperLink* link = odometry.tracker().mapperLink();
    ASSERT_NE(link, nullptr);
    const bool pipeline_owns = dynamic_cast<const mapping::ThreadedMapperLink*>(link) != nullptr;
    const bool odometry_owns = odometry.inlineMapper() != nullptr;
    EXPECT_EQ(static_cast<int>(pipeline_owns) + static_cast<int>(odometry_owns), 1);
    EXPECT_EQ(pipeline_owns, threaded);
    if (odometry_owns) {
      EXPECT_EQ(link, odometry.inlineMapper());
    }
  }
}

// The mapper thread runs inside the mapping library, yet takes its real-time settings like the
// other three: pinned to CPU 0, it still runs there when it finishes.
TEST(Pipeline, MapperThreadTakesItsRealTimeSettings) {
  PipelineConfig c = baseConfig(true);
  c.mapper_thread.cpu = 0;
  static std::atomic<int> mapper_cpus{-1}, mapper_on_cpu0{-1};
  c.on_thread_exit = [](const char* name, void*) {
    if (std::string_view(name) != "mapper") return;
    cpu_set_t set;
    CPU_ZERO(&set);
    if (sched_getaffinity(0, sizeof(set), &set) != 0) return;
    mapper_cpus.store(CPU_COUNT(&set));
    mapper_on_cpu0.store(CPU_ISSET(0, &set) ? 1 : 0);
  };
  PipelineCounters counts;
  (void)run(c, 100, &counts);
  EXPECT_EQ(counts.frames_processed.load(), 100u);
  EXPECT_EQ(mapper_cpus.load(), 1) << "the mapper thread was not pinned";
  EXPECT_EQ(mapper_on_cpu0.load(), 1);
}

// Effective capabilities of the calling thread (threads it starts inherit them).
bool setSysNice(bool on) {
  __user_cap_header_struct hdr{_LINUX_CAPABILITY_VERSION_3, 0};
  __user_cap_data_struct data[2]{};
  if (syscall(SYS_capget, &hdr, data) != 0) return false;
  if (on) {
    data[0].effective |= data[0].permitted & (1u << CAP_SYS_NICE);
  } else {
    data[0].effective &= ~(1u << CAP_SYS_NICE);
  }
  return syscall(SYS_capset, &hdr, data) == 0;
}

// Without the right to SCHED_FIFO (no CAP_SYS_NICE, RLIMIT_RTPRIO 0), each thread's refusal is
// one line naming the thread, and the flight goes on.
TEST(Pipeline, RefusedFifoIsOneLinePerThreadAndTheRunGoesOn) {
  rlimit old_rt{};
  ASSERT_EQ(getrlimit(RLIMIT_RTPRIO, &old_rt), 0);
  rlimit no_rt = old_rt;
  no_rt.rlim_cur = 0;
  ASSERT_EQ(setrlimit(RLIMIT_RTPRIO, &no_rt), 0);
  ASSERT_TRUE(setSysNice(false));
  PipelineConfig c = baseConfig(true);
  for (ThreadSettings* t : {&c.camera_thread, &c.tracker_thread, &c.mapper_thread, &c.output_thread}) {
    t->fifo_priority = 10;
  }
  MemoryCamera camera(&flight().frames, 100, kRateHz, kT0Ns);
  auto p = Pipeline::create(c, camera, flight().cam);
  ASSERT_TRUE(p) << p.status().toString();
  RecordingSink sink(128);
  (*p)->addSink(&sink);
  const Status started = (*p)->start();
  const Status ended = (*p)->wait();
  EXPECT_TRUE(setSysNice(true));
  EXPECT_EQ(setrlimit(RLIMIT_RTPRIO, &old_rt), 0);
  ASSERT_TRUE(started) << started.toString();
  EXPECT_TRUE(ended) << ended.toString();
  EXPECT_EQ((*p)->counters().frames_processed.load(), 100u);
  const std::string report = (*p)->threadReport();
  std::istringstream lines(report);
  std::vector<std::string> got;
  for (std::string line; std::getline(lines, line);) got.push_back(line);
  ASSERT_EQ(got.size(), 4u) << report;
  for (const char* name : {"camera", "tracker", "mapper", "output"}) {
    const std::string want = std::string(name) + " thread: SCHED_FIFO priority 10 refused";
    EXPECT_EQ(std::count_if(got.begin(), got.end(), [&](const std::string& l) { return l.rfind(want, 0) == 0; }), 1)
        << want << " in\n"
        << report;
  }
}

// Resident set size from /proc/self/statm, read without operator new.
std::int64_t residentBytes() {
  const int fd = ::open("/proc/self/statm", O_RDONLY);
  if (fd < 0) return -1;
  char buf[128] = {};
  const ssize_t n = ::read(fd, buf, sizeof(buf) - 1);
  ::close(fd);
  if (n <= 0) return -1;
  char* end = nullptr;
  (void)std::strtoll(buf, &end, 10);                       // size
  const long long pages = std::strtoll(end, nullptr, 10);  // resident
  return pages * ::sysconf(_SC_PAGESIZE);
}

// The resident pages of the process's anonymous mappings (heap, thread stacks, mmap'd pools:
// where growth would show), counted with mincore over /proc/self/maps, read without operator
// new. Under qemu-user this is the figure to use: qemu emulates /proc/self/maps (the guest's
// mappings only) but passes /proc/self/statm through to the host, where qemu's own translation
// cache and allocations grow as new guest code runs.
// Natively it is the kernel's RssAnon less the shared libraries' copied-on-write data pages,
// which do not change after start-up (175.3 against 181.4 MiB at the end of PipelineLongRun).
std::int64_t anonResidentBytes() {
  static char buf[1 << 18];  // the whole maps file: one read per call, parsed after it
  static unsigned char vec[4096];
  const int fd = ::open("/proc/self/maps", O_RDONLY);
  if (fd < 0) return -1;
  std::size_t len = 0;
  for (ssize_t n; len < sizeof(buf) - 1 && (n = ::read(fd, buf + len, sizeof(buf) - 1 - len)) > 0;) {
    len += static_cast<std::size_t>(n);
  }
  ::close(fd);
  if (len == sizeof(buf) - 1) return -1;  // truncated: better no figure than a wrong one
  buf[len] = '\0';
  const std::uintptr_t page = static_cast<std::uintptr_t>(::sysconf(_SC_PAGESIZE));
  std::int64_t pages = 0;
  for (char* line = buf; *line != '\0';) {
    char* eol = std::strchr(line, '\n');
    if (eol != nullptr) *eol = '\0';
    // "begin-end perms offset dev inode [path]": anonymous when the inode is 0.
    unsigned long long begin = 0, end = 0, inode = 1;
    char perms[8] = {};
    if (std::sscanf(line, "%llx-%llx %7s %*x %*s %llu", &begin, &end, perms, &inode) == 4 && inode == 0 &&
        perms[0] == 'r' && std::strstr(line, "[vvar]") == nullptr && std::strstr(line, "[vsyscall]") == nullptr) {
      for (std::uintptr_t a = begin; a < end;) {
        const std::uintptr_t chunk = std::min<std::uintptr_t>(end - a, sizeof(vec) * page);
        if (::mincore(reinterpret_cast<void*>(a), chunk, vec) != 0) break;
        for (std::uintptr_t i = 0; i < chunk / page; ++i) pages += vec[i] & 1;
        a += chunk;
      }
    }
    if (eol == nullptr) break;
    line = eol + 1;
  }
  return pages * static_cast<std::int64_t>(page);
}

// A "Key: N kB" line of /proc/self/status, in bytes (-1 when absent).
std::int64_t statusBytes(const char* key) {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (f == nullptr) return -1;
  char line[256];
  long long kb = -1;
  const std::size_t n = std::strlen(key);
  while (std::fgets(line, sizeof(line), f) != nullptr) {
    if (std::strncmp(line, key, n) == 0 && line[n] == ':' && std::sscanf(line + n + 1, "%lld", &kb) == 1) break;
  }
  std::fclose(f);
  return kb < 0 ? -1 : kb * 1024;
}

std::int64_t peakResidentBytes() { return statusBytes("VmHWM"); }

// The published poses through the MAVLink sink and the independent decoder (node-mavlink), in
// lock step: at every loop correction a flight controller must see reset_counter rise; a pose
// that steps away from its neighbours without it would be taken as motion. Returns the decoded ODOMETRY count, -1 when
// skipped.
int checkMavlinkAnnouncesCorrections(const std::vector<PoseMsg>& poses) {
  std::string why_not;
  const auto node = testsupport::findDecoder(&why_not);
  if (!node) {
    std::printf("MAVLink decoder check skipped: %s\n", why_not.c_str());
    return -1;
  }
  const auto deadline = std::chrono::steady_clock::now() + testsupport::hangGuard(std::chrono::seconds(120));
  std::uint64_t valid = 0;
  for (const PoseMsg& m : poses) valid += m.pose_valid ? 1 : 0;
  testsupport::DecoderProcess decoder;
  // Heartbeats follow the wall clock here: the decoder is told to expect at most one a pose.
  EXPECT_TRUE(decoder.start(*node, testsupport::decoderScript(), static_cast<int>(2 * valid),
                            testsupport::hangGuard(std::chrono::seconds(100))));
  const int port = testsupport::waitForDecoderPort(decoder, deadline);
  EXPECT_GT(port, 0) << "decoder did not report its port";
  if (port <= 0) return 0;
  output::MavlinkSinkConfig mc;
  mc.udp = {"127.0.0.1", static_cast<std::uint16_t>(port), "127.0.0.1", 0};
  auto mav = output::MavlinkSink::create(mc);
  EXPECT_TRUE(mav) << mav.status().toString();
  if (!mav) return 0;
  struct Decoded {
    Eigen::Vector3d p;
    int reset_counter;
  };
  std::vector<Decoded> odo;
  std::uint64_t datagrams = 0;
  for (const PoseMsg& m : poses) {
    (*mav)->onPose(m);
    const output::MavlinkSinkStats& s = (*mav)->stats();
    const std::uint64_t sent = s.heartbeats + s.odometry + s.vision_position;
    while (datagrams < sent) {
      auto line = decoder.readLine(deadline);
      if (!line) {
        ADD_FAILURE() << "decoder stopped answering";
        return 0;
      }
      testsupport::JsonReader r(*line);
      auto obj = r.object();
      if (!obj || !obj->count("i")) continue;
      ++datagrams;
      if (obj->count("msgid") && static_cast<int>(testsupport::num(*obj, "msgid")) == 331) {
        odo.push_back(
            {Eigen::Vector3d(testsupport::num(*obj, "x"), testsupport::num(*obj, "y"), testsupport::num(*obj, "z")),
             static_cast<int>(testsupport::num(*obj, "reset_counter"))});
      }
    }
  }
  EXPECT_EQ(odo.size(), valid);
  // A step: the move into pose k differs from the moves before and after it (a correction
  // shifts one pose against its neighbours; the ping-pong flight's reversals and the
  // initialiser's reference pose change the motion once and keep it).
  int announced = 0, jumps = 0;
  constexpr double kJumpM = 0.005;
  const auto move = [&](std::size_t k) { return Eigen::Vector3d(odo[k].p - odo[k - 1].p); };
  for (std::size_t k = 1; k < odo.size(); ++k) announced += odo[k].reset_counter != odo[k - 1].reset_counter ? 1 : 0;
  for (std::size_t k = 3; k + 1 < odo.size(); ++k) {
    const Eigen::Vector3d v = move(k);
    if ((v - move(k - 1)).norm() <= kJumpM || (v - move(k + 1)).norm() <= kJumpM) continue;
    ++jumps;
    EXPECT_NE(odo[k].reset_counter, odo[k - 1].reset_counter)
        << "ODOMETRY " << k << " steps " << (v - move(k - 1)).norm() << " m, reset_counter " << odo[k].reset_counter;
  }
  std::printf("MAVLink: %zu ODOMETRY decoded, %d reset_counter steps, %d steps over %.3f m\n", odo.size(), announced,
              jumps, kJumpM);
  return static_cast<int>(odo.size());
}

// With relocalisation and loop closure on (the ping-pong flight flies back over its own
// ground: loops close, corrections reach the poses): tracker, mapper and output threads
// allocate nothing after a warm-up of 100 frames, over 4,900 more (the loop thread may: Ceres); resident memory from
// frame 500 to the end grows by under 1 MiB. Under qemu the flight is 1,500 frames (1,400 after warm-up, the window
// 1,000) and the memory checked is the guest's anonymous resident memory (anonResidentBytes), since statm there is
// qemu's own: the same checks on the same code, while the figures of record (5,000 frames, the kernel's RSS) come from
// the native run.
TEST(PipelineLongRun, NoAllocationAndFlatResidentMemory) {
  constexpr std::int64_t kFrames = kUnderEmulation ? 1500 : 5000;
  constexpr std::uint64_t kWarmUp = 100;
  constexpr std::uint64_t kRssFrom = 500;
  const char* kThreads[] = {"tracker", "mapper", "output"};
  PipelineConfig c = baseConfig(true);
  c.vocabulary_path = FLYVO_VOCAB_FILE;
  // Capacities the flight fills early, so that memory is measured at capacity.
  c.relocaliser.max_keyframes = 30;
  c.loop_closure.detector.max_keyframes = 60;
  c.loop_closure.pose_graph.max_keyframes = 60;
  c.loop_closure.pose_graph.max_loops = 10;
  c.on_thread_start = [](const char* name, void*) { (void)testsupport::registerThisThread(name); };
  // Each thread's counts as it finishes its work, before its thread-local teardown (OpenCV's
  // allocates): that is after the flight.
  static testsupport::AllocCounts at_exit[3];
  static const char* const kNames[] = {"tracker", "mapper", "output"};
  c.on_thread_exit = [](const char* name, void*) {
    for (int i = 0; i < 3; ++i) {
      if (std::string_view(name) == kNames[i]) {
        at_exit[i] = testsupport::registeredThreadAllocs(name).value_or(testsupport::AllocCounts{});
      }
    }
  };

  struct WatchSink final : PoseSink {
    std::uint64_t count = 0, valid = 0, resets = 0;
    testsupport::AllocCounts at_warm_up[3]{};
    std::uint64_t last = 0;  // the pose count of the last frame
    bool warm = false;
    std::int64_t rss_from = -1, rss_end = -1, anon_from = -1, anon_end = -1;
    const char* const* names = nullptr;
    std::vector<PoseMsg> recorded;  // its capacity fixed before the flight: recording allocates nothing
    void onPose(const PoseMsg& m) override {
      if (recorded.size() < recorded.capacity()) recorded.push_back(m);
      ++count;
      if (m.pose_valid) ++valid;
      resets = m.reset_counter;
      if (count == kWarmUp) {
        for (int i = 0; i < 3; ++i)
          at_warm_up[i] = testsupport::registeredThreadAllocs(names[i]).value_or(testsupport::AllocCounts{});
        warm = true;
        // FLYVO_ALLOC_TRAP=N: print where the next N allocations come from.
        if (const char* trap = std::getenv("FLYVO_ALLOC_TRAP"))
          testsupport::reportRegisteredAllocations(std::atoi(trap));
      }
      if (count == kRssFrom) {
        rss_from = residentBytes();
        anon_from = anonResidentBytes();
      }
      if (count == last) {
        rss_end = residentBytes();
        anon_end = anonResidentBytes();
      }
    }
  } sink;
  sink.names = kThreads;
  sink.last = kFrames + 1;  // every frame and the initialiser's reference pose
  // Written once before the flight, so that its pages do not show as growth during it.
  sink.recorded.resize(static_cast<std::size_t>(kFrames) + 8);
  sink.recorded.clear();

  MemoryCamera camera(&flight().frames, kFrames, kRateHz, kT0Ns);
  auto p = Pipeline::create(c, camera, flight().cam);
  ASSERT_TRUE(p) << p.status().toString();
  (*p)->addSink(&sink);
  ASSERT_TRUE((*p)->start());
  ASSERT_TRUE((*p)->wait());
  ASSERT_TRUE(sink.warm);
  EXPECT_EQ((*p)->counters().frames_processed.load(), static_cast<std::uint64_t>(kFrames));
  // Still the first map at the end: allocation-free tracking, not a re-initialising loop (the
  // published reset_counter also counts the loop corrections).
  EXPECT_EQ((*p)->odometry().resetCounter(), 0u);
  // Each correction raises the counter on the next pose; one the loop thread finishes after the
  // last frame has no pose to ride on.
  EXPECT_LE(sink.resets, static_cast<std::uint64_t>((*p)->loopCorrections()));
  // How many loops close depends on how many keyframes the mapper took, which a loaded machine
  // lowers (the tracker never waits for the mapper); the loop closer's results are asserted
  // where they are deterministic, in the replay and loop tests. Here: whatever the loop thread
  // did, the flight threads allocated nothing and every correction was announced.
  std::printf("loop corrections during the flight: %d\n", (*p)->loopCorrections());
  EXPECT_NE(checkMavlinkAnnouncesCorrections(sink.recorded), 0);
  EXPECT_GE(sink.valid, static_cast<std::uint64_t>(kFrames) - 120) << "valid poses " << sink.valid;
  ASSERT_EQ(sink.count, sink.last);
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(testsupport::registeredThreadAllocs(kThreads[i])) << kThreads[i] << " never registered";
    EXPECT_EQ(at_exit[i].allocations - sink.at_warm_up[i].allocations, 0u)
        << kThreads[i] << " allocated " << (at_exit[i].bytes - sink.at_warm_up[i].bytes) << " bytes after warm-up";
  }
  constexpr double kMiB = 1024.0 * 1024.0;
  std::printf("resident (statm): %.1f MiB at frame %llu, %.1f MiB at frame %llu (+%.3f MiB); peak %.1f MiB\n",
              static_cast<double>(sink.rss_from) / kMiB, static_cast<unsigned long long>(kRssFrom),
              static_cast<double>(sink.rss_end) / kMiB, static_cast<unsigned long long>(sink.count),
              static_cast<double>(sink.rss_end - sink.rss_from) / kMiB,
              static_cast<double>(peakResidentBytes()) / kMiB);
  std::printf("anonymous resident (mincore): %.1f MiB at frame %llu, %.1f MiB at the end (+%.3f MiB)\n",
              static_cast<double>(sink.anon_from) / kMiB, static_cast<unsigned long long>(kRssFrom),
              static_cast<double>(sink.anon_end) / kMiB, static_cast<double>(sink.anon_end - sink.anon_from) / kMiB);
  (*p)->printSummary(stdout);
  if (kSanitized) {
    // The sanitizer's runtime keeps shadow memory and quarantines freed blocks, so resident
    // memory says nothing about flyvo's own; the native run checks it. The allocation counts
    // above hold under the sanitizers too.
    std::printf("resident memory not checked under a sanitizer\n");
    return;
  }
  if (!kUnderEmulation) {
    // The guest's measure checked against the kernel's own count, where that is the process's:
    // it only misses the libraries' written data pages (3.4 % here).
    const std::int64_t anon_now = anonResidentBytes(), rss_anon = statusBytes("RssAnon");
    std::printf("anonymous resident now: %.1f MiB (mincore), %.1f MiB (RssAnon)\n",
                static_cast<double>(anon_now) / kMiB, static_cast<double>(rss_anon) / kMiB);
    EXPECT_NEAR(static_cast<double>(anon_now), static_cast<double>(rss_anon), 0.05 * static_cast<double>(rss_anon));
  }
  const std::int64_t from = kUnderEmulation ? sink.anon_from : sink.rss_from;
  const std::int64_t end = kUnderEmulation ? sink.anon_end : sink.rss_end;
  EXPECT_GT(from, 0);
  EXPECT_GT(end, 0);
  EXPECT_LT(static_cast<double>(end - from) / kMiB, 1.0);
}

}  // namespace
}  // namespace flyvo::pipeline
