#include "flyvo/pipeline/pipeline.h"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <semaphore>
#include <string>
#include <thread>
#include <vector>

#include "flyvo/core/spsc_ring.h"
#include "flyvo/mapping/mapper.h"
#include "flyvo/pipeline/pipeline_params.h"
#include "flyvo/reloc/map_relocaliser.h"
#include "loop_stage.h"

namespace flyvo::pipeline {

static_assert(RingMessage<output::PoseMsg>, "PoseMsg travels through a ring");
using frontend::TrackingState;
using output::PoseMsg;
using output::PoseSink;
using output::PoseState;
static_assert(static_cast<int>(PoseState::kInitialising) == static_cast<int>(TrackingState::kInitialising) &&
                  static_cast<int>(PoseState::kTracking) == static_cast<int>(TrackingState::kTracking) &&
                  static_cast<int>(PoseState::kLost) == static_cast<int>(TrackingState::kLost),
              "PoseMsg::state carries frontend::TrackingState's values");

Status PipelineConfig::validate() const {
  if (Status s = odometry.validate(); !s) return s;
  if (Status s = config::check(*this, "PipelineConfig."); !s) return s;
  if (!vocabulary_path.empty()) {
    if (Status s = relocaliser.validate(); !s) return s;
    if (Status s = loop_closure.validate(); !s) return s;
  }
  const std::pair<const char*, const ThreadSettings*> threads[] = {{"threads.camera.", &camera_thread},
                                                                   {"threads.tracker.", &tracker_thread},
                                                                   {"threads.mapper.", &mapper_thread},
                                                                   {"threads.output.", &output_thread},
                                                                   {"threads.loop.", &loop_thread}};
  for (const auto& [prefix, t] : threads) {
    if (Status s = config::check(*t, prefix); !s) return s;
  }
  return Status::ok();
}

namespace {

// Waits are bounded so that stop flags are seen even without a wake-up.
constexpr auto kWaitSlice = std::chrono::milliseconds(50);
// Keyframes in flight from the mapper to the loop thread (a keyframe comes every few frames).
constexpr int kLoopSlots = 4;
constexpr std::int64_t kDequeueTimeoutNs = 100'000'000;

void bump(std::atomic<std::uint64_t>& a, std::uint64_t by = 1) {
  a.store(a.load(std::memory_order_relaxed) + by, std::memory_order_relaxed);
}

struct FrameSlot {
  Image8 img;
  hal::FrameMeta meta;
};

std::string applyThreadSettings(pthread_t t, const char* name, const ThreadSettings& s) {
  std::string report;
  const std::string tname = std::string("flyvo-") + name;
  (void)pthread_setname_np(t, tname.substr(0, 15).c_str());
  if (s.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(s.cpu, &set);
    if (int e = pthread_setaffinity_np(t, sizeof(set), &set); e != 0) {
      report += std::string(name) + " thread: CPU affinity " + std::to_string(s.cpu) + " refused (" + std::strerror(e) +
                "), running unpinned\n";
    }
  }
  if (s.fifo_priority > 0) {
    sched_param sp{};
    sp.sched_priority = s.fifo_priority;
    if (int e = pthread_setschedparam(t, SCHED_FIFO, &sp); e != 0) {
      report += std::string(name) + " thread: SCHED_FIFO priority " + std::to_string(s.fifo_priority) + " refused (" +
                std::strerror(e) + "), running on the default scheduler\n";
    }
  }
  return report;
}

}  // namespace

struct Pipeline::Impl {
  Impl(const PipelineConfig& c, hal::Camera& cam_in, const CameraModel& model, PipelineCounters& counters_in)
      : config(c),
        camera(cam_in),
        cam(model),
        counters(counters_in),
        slots(static_cast<std::size_t>(c.frame_slots)),
        frames(static_cast<std::size_t>(c.frame_slots)),
        free_slots(static_cast<std::size_t>(c.frame_slots)),
        latest(frames),
        poses(static_cast<std::size_t>(c.pose_ring)),
        perf(16) {}

  Status setUp();
  void cameraLoop();
  void trackerLoop();
  void outputLoop();
  // One frame through the tracker; false when there was nothing to track.
  void track(std::int32_t slot);
  void deliver(const PoseMsg& pose);
  void correct(const odometry::OdometryResult& o, SE3* T_w_c, std::uint8_t* reset_counter);
  void flushSinks();
  void runSequential();
  // The next usable frame: kFrame (counted, right size), kEndOfStream, or kError (camera_status
  // set). Timeouts and unusable frames are handled here.
  hal::DequeueResult nextFrame(hal::FrameView* fv);
  void copyIn(const hal::FrameView& fv, std::int32_t slot);
  void threadStart(const char* name) {
    if (config.on_thread_start != nullptr) config.on_thread_start(name, config.on_thread_start_user);
  }
  void threadExit(const char* name) {
    if (config.on_thread_exit != nullptr) config.on_thread_exit(name, config.on_thread_start_user);
  }

  PipelineConfig config;
  hal::Camera& camera;
  CameraModel cam;
  PipelineCounters& counters;
  // Declared in borrowing order: the mapper thread consults the relocaliser, the odometry
  // borrows the mapper link.
  std::unique_ptr<reloc::MapRelocaliser> relocaliser;
  std::unique_ptr<LoopStage> loop;                      // borrows the relocaliser; the mapper feeds it
  std::unique_ptr<mapping::ThreadedMapperLink> mapper;  // threaded run only
  odometry::Odometry odometry;

  std::vector<FrameSlot> slots;
  DynamicSpscRing<std::int32_t> frames;      // camera -> tracker
  DynamicSpscRing<std::int32_t> free_slots;  // tracker -> camera
  LatestWins<std::int32_t> latest;
  DynamicSpscRing<PoseMsg> poses;  // tracker -> output
  std::counting_semaphore<> frame_sem{0};
  std::counting_semaphore<> slot_sem{0};  // lossless only: a slot came back
  std::counting_semaphore<> pose_sem{0};
  std::vector<PoseSink*> sinks;

  PerfRegistry perf;
  PerfCounter* c_capture = nullptr;
  PerfCounter* c_track = nullptr;
  PerfCounter* c_pyramid = nullptr;
  PerfCounter* c_align = nullptr;
  PerfCounter* c_reproject = nullptr;
  PerfCounter* c_pose = nullptr;
  PerfCounter* c_structure = nullptr;
  PerfCounter* c_keyframe = nullptr;
  PerfCounter* c_mapper = nullptr;
  PerfCounter* c_output = nullptr;
  PerfCounter* c_latency = nullptr;

  std::atomic<bool> stop_requested{false};
  std::atomic<bool> camera_done{false};
  std::atomic<bool> tracker_done{false};
  std::atomic<bool> running{false};
  Status camera_status;  // written by the camera thread before camera_done
  std::string thread_report;
  std::thread camera_thread, tracker_thread, output_thread;
  std::int64_t last_flush_ns = 0;
  bool started = false;
};

Status Pipeline::Impl::setUp() {
  // The threaded run's one depth filter, on the mapper thread; sequentially the odometry
  // composes an inline one.
  if (config.threaded && config.odometry.tracker.use_depth_filter) {
    const CameraModel tracking = config.odometry.tracker.trackingCamera(cam);
    mapping::MapperConfig mc = config.odometry.tracker.mapperConfig(tracking);
    mc.job_slots = config.mapper_slots;
    auto link = mapping::ThreadedMapperLink::create(mc, tracking);
    if (!link) return {link.status().code(), "mapper: " + link.status().message()};
    mapper = std::move(*link);
  }
  if (Status s = odometry.configure(config.odometry, cam, mapper.get()); !s) return s;
  for (FrameSlot& slot : slots) slot.img = Image8(cam.width, cam.height);
  for (std::size_t i = 0; i < slots.size(); ++i) (void)free_slots.try_push(static_cast<std::int32_t>(i));
  struct Named {
    const char* name;
    PerfCounter** counter;
  };
  for (const Named& n : {Named{"capture", &c_capture}, Named{"track", &c_track}, Named{"pyramid", &c_pyramid},
                         Named{"sparse_align", &c_align}, Named{"reproject", &c_reproject}, Named{"pose", &c_pose},
                         Named{"structure", &c_structure}, Named{"keyframe", &c_keyframe},
                         Named{"mapper_update", &c_mapper}, Named{"output", &c_output}, Named{"latency", &c_latency}}) {
    auto r = perf.add(n.name);
    if (!r) return r.status();
    *n.counter = *r;
  }
  perf.freeze();
  if (!config.vocabulary_path.empty()) {
    if (!config.odometry.tracker.use_depth_filter) {
      return {Errc::kInvalid, "relocalisation needs the mapper: tracker.use_depth_filter must be on"};
    }
    auto r =
        reloc::MapRelocaliser::create(config.relocaliser, config.vocabulary_path, odometry.tracker().trackingCamera());
    if (!r) return r.status();
    relocaliser = std::move(*r);
    (void)odometry.setRelocaliser(relocaliser.get());
    if (config.loop_closure.enabled) {
      auto l = LoopStage::create(config.loop_closure, config.vocabulary_path, odometry.tracker().trackingCamera(),
                                 relocaliser.get(), kLoopSlots);
      if (!l) return l.status();
      loop = std::move(*l);
      (void)odometry.setRelocaliser(loop.get());
    }
  }
  return Status::ok();
}

hal::DequeueResult Pipeline::Impl::nextFrame(hal::FrameView* fv) {
  while (!stop_requested.load(std::memory_order_acquire)) {
    const hal::DequeueResult r = camera.dequeue(kDequeueTimeoutNs, fv);
    if (r == hal::DequeueResult::kTimeout) continue;
    if (r == hal::DequeueResult::kEndOfStream) return r;
    if (r != hal::DequeueResult::kFrame) {
      camera_status = camera.lastError();
      if (camera_status)
        camera_status = Status(Errc::kDisconnected, std::string(camera.backendName()) + ": camera failed");
      bump(counters.camera_errors);
      return hal::DequeueResult::kError;
    }
    bump(counters.frames_captured);
    if (fv->meta.dropped_before > 0) {
      // A gap the backend made itself (an unreadable image) is a skip, not a device drop.
      const std::uint64_t skipped = camera.skippedFrames();
      const std::uint64_t new_skips = skipped - counters.frames_skipped.load(std::memory_order_relaxed);
      counters.frames_skipped.store(skipped, std::memory_order_relaxed);
      if (fv->meta.dropped_before > new_skips) bump(counters.camera_gaps, fv->meta.dropped_before - new_skips);
    }
    const ImageView8& src = fv->gray8;
    if (src.data != nullptr && src.width == cam.width && src.height == cam.height) return r;
    bump(counters.camera_errors);  // a frame of the wrong size or format: never tracked
    camera.requeue(*fv);
  }
  return hal::DequeueResult::kEndOfStream;
}

void Pipeline::Impl::copyIn(const hal::FrameView& fv, std::int32_t slot) {
  FrameSlot& dst = slots[static_cast<std::size_t>(slot)];
  const ImageView8& src = fv.gray8;
  for (int y = 0; y < src.height; ++y) {
    std::memcpy(dst.img.view().row(y), src.row(y), static_cast<std::size_t>(src.width));
  }
  dst.meta = fv.meta;
}

void Pipeline::Impl::cameraLoop() {
  threadStart("camera");
  hal::FrameView fv;
  while (nextFrame(&fv) == hal::DequeueResult::kFrame) {
    const std::int64_t t0 = nowNs();
    std::int32_t slot = -1;
    bool have_slot = free_slots.try_pop(slot);
    while (!have_slot && config.lossless && !stop_requested.load(std::memory_order_acquire)) {
      (void)slot_sem.try_acquire_for(kWaitSlice);
      have_slot = free_slots.try_pop(slot);
    }
    if (!have_slot) {
      bump(counters.frames_dropped_no_slot);
      camera.requeue(fv);
      continue;
    }
    copyIn(fv, slot);
    camera.requeue(fv);
    // The ring has a place per slot, so this cannot be refused.
    (void)latest.publish(slot);
    c_capture->record(nowNs() - t0);
    frame_sem.release();
  }
  counters.frames_skipped.store(camera.skippedFrames(), std::memory_order_relaxed);  // trailing skips too
  camera.stop();
  camera_done.store(true, std::memory_order_release);
  frame_sem.release();
  threadExit("camera");
}

void Pipeline::Impl::track(std::int32_t slot) {
  const FrameSlot& f = slots[static_cast<std::size_t>(slot)];
  const std::int64_t t0 = nowNs();
  const bool tracking = odometry.state() == frontend::TrackingState::kTracking;
  const odometry::OdometryResult o = odometry.processFrame(std::as_const(f.img).view(), f.meta.t_ns);
  const std::int64_t t1 = nowNs();
  bump(counters.frames_processed);
  if (o.frame.pose_valid) bump(counters.frames_tracked);
  if (tracking) {
    const frontend::StageTimesNs& st = o.frame.times;
    c_track->record(t1 - t0);
    c_pyramid->record(st.pyramid);
    c_align->record(st.sparse_align);
    c_reproject->record(st.reproject);
    c_pose->record(st.pose);
    c_structure->record(st.structure);
    c_keyframe->record(st.keyframe);
  }
  c_latency->record(t1 - f.meta.t_received_ns);
  SE3 T_w_c = o.frame.T_w_c;
  std::uint8_t reset_counter = o.reset_counter;
  if (loop) correct(o, &T_w_c, &reset_counter);
  PoseMsg m;
  m.frame_id = o.frame.frame_id;
  m.sequence = f.meta.sequence;
  m.t_ns = f.meta.t_ns;
  m.t_received_ns = f.meta.t_received_ns;
  m.t_pose_ns = t1;
  m.setPose(T_w_c);
  m.quality = o.frame.quality;
  m.n_inliers = o.frame.n_inliers;
  m.state = static_cast<std::uint8_t>(o.frame.state);
  m.reset_counter = reset_counter;
  m.pose_valid = o.frame.pose_valid;
  m.is_keyframe = o.frame.is_keyframe;
  if (o.initialised_now && o.init_reference) {
    // The world origin: the initialiser's reference frame, earlier than this one.
    PoseMsg ref = m;
    ref.t_ns = o.init_reference->t_ns;
    ref.setPose(o.init_reference->T_w_c);
    ref.is_keyframe = true;
    bump(counters.frames_tracked);  // its pose goes out now
    deliver(ref);
  }
  deliver(m);
  counters.mapper_jobs_dropped.store(odometry.tracker().mapperJobsDropped(), std::memory_order_relaxed);
  counters.keyframes_refused.store(odometry.tracker().keyframesUnseeded(), std::memory_order_relaxed);
}

// Loop closure publishes T_world_odom * T_odom_c. Each correction moves the published pose at
// once, so it raises reset_counter (a flight controller resets its vision fusion on it).
void Pipeline::Impl::correct(const odometry::OdometryResult& o, SE3* T_w_c, std::uint8_t* reset_counter) {
  if (o.frame.is_keyframe) loop->keyframeTime(o.frame.frame_id, o.frame.t_ns);
  if (!config.threaded) (void)loop->drain();
  const loop::Correction c = loop->correction();
  if (c.generation == 0) return;
  *T_w_c = c.S_w_odom().applyToPose(*T_w_c);
  *reset_counter = static_cast<std::uint8_t>(*reset_counter + c.generation);
}

void Pipeline::Impl::deliver(const PoseMsg& pose) {
  if (!config.threaded) {
    const std::int64_t t0 = nowNs();
    for (PoseSink* s : sinks) s->onPose(pose);
    c_output->record(nowNs() - t0);
    return;
  }
  if (!poses.try_push(pose)) {
    bump(counters.poses_dropped);
    return;
  }
  pose_sem.release();
}

void Pipeline::Impl::flushSinks() {
  for (PoseSink* s : sinks) s->flush();
  last_flush_ns = nowNs();
}

void Pipeline::Impl::trackerLoop() {
  threadStart("tracker");
  const auto give_back = [this](const std::int32_t& stale) { (void)free_slots.try_push(stale); };
  const auto take = [&](std::int32_t* slot) {
    if (config.lossless) return frames.try_pop(*slot);
    const bool got = latest.takeLatest(*slot, give_back);
    counters.frames_dropped_stale.store(latest.staleDropped(), std::memory_order_relaxed);
    return got;
  };
  for (;;) {
    std::int32_t slot = -1;
    // After camera_done one more look: the camera published its last frame before the flag.
    const bool done = camera_done.load(std::memory_order_acquire);
    if (take(&slot)) {
      track(slot);
      (void)free_slots.try_push(slot);
      if (config.lossless) slot_sem.release();
      continue;
    }
    if (done) break;
    (void)frame_sem.try_acquire_for(kWaitSlice);
  }
  tracker_done.store(true, std::memory_order_release);
  pose_sem.release();
  threadExit("tracker");
}

void Pipeline::Impl::outputLoop() {
  threadStart("output");
  const auto period_ns = static_cast<std::int64_t>(config.flush_period_s * 1e9);
  last_flush_ns = nowNs();
  for (;;) {
    PoseMsg m;
    if (poses.try_pop(m)) {
      const std::int64_t t0 = nowNs();
      for (PoseSink* s : sinks) s->onPose(m);
      c_output->record(nowNs() - t0);
    } else if (tracker_done.load(std::memory_order_acquire)) {
      if (poses.empty()) break;
      continue;
    } else {
      (void)pose_sem.try_acquire_for(kWaitSlice);
    }
    if (nowNs() - last_flush_ns >= period_ns) flushSinks();
  }
  flushSinks();
  threadExit("output");
}

void Pipeline::Impl::runSequential() {
  const auto period_ns = static_cast<std::int64_t>(config.flush_period_s * 1e9);
  last_flush_ns = nowNs();
  running.store(true);
  std::int32_t slot = -1;
  (void)free_slots.try_pop(slot);
  hal::FrameView fv;
  while (nextFrame(&fv) == hal::DequeueResult::kFrame) {
    const std::int64_t t0 = nowNs();
    copyIn(fv, slot);
    camera.requeue(fv);
    c_capture->record(nowNs() - t0);
    track(slot);
    if (nowNs() - last_flush_ns >= period_ns) flushSinks();
  }
  counters.frames_skipped.store(camera.skippedFrames(), std::memory_order_relaxed);  // trailing skips too
  camera.stop();
  flushSinks();
  running.store(false);
}

// ---------------------------------------------------------------------------------------------

Pipeline::Pipeline() = default;

Pipeline::~Pipeline() {
  if (impl_ && impl_->started && impl_->config.threaded) {
    requestStop();
    (void)wait();
  }
}

Result<std::unique_ptr<Pipeline>> Pipeline::create(const PipelineConfig& config, hal::Camera& camera,
                                                   const CameraModel& cam) {
  if (Status s = config.validate(); !s) return s;
  if (cam.width <= 0 || cam.height <= 0) return Status(Errc::kInvalid, "pipeline: camera size must be positive");
  std::unique_ptr<Pipeline> p(new Pipeline());
  p->impl_ = std::make_unique<Impl>(config, camera, cam, p->counters_);
  if (Status s = p->impl_->setUp(); !s) return s;
  return p;
}

void Pipeline::addSink(PoseSink* sink) {
  if (sink != nullptr && !impl_->started) impl_->sinks.push_back(sink);
}

Status Pipeline::start() {
  Impl& m = *impl_;
  if (m.started) return {Errc::kInvalid, "pipeline: start() called twice"};
  m.started = true;
  if (Status s = m.camera.start(); !s) return {s.code(), std::string(m.camera.backendName()) + ": " + s.message()};
  if (!m.config.threaded) {
    m.runSequential();
    return m.camera_status;
  }
  m.running.store(true);
  if (m.mapper != nullptr) {
    static constexpr auto kOnMapper = [](void* user) { static_cast<Impl*>(user)->threadStart("mapper"); };
    static constexpr auto kOffMapper = [](void* user) { static_cast<Impl*>(user)->threadExit("mapper"); };
    if (Status s = m.mapper->start(kOnMapper, kOffMapper, &m, m.c_mapper); !s) return s;
  }
  if (m.loop != nullptr) {
    static constexpr auto kOnLoop = [](void* user) { static_cast<Impl*>(user)->threadStart("loop"); };
    static constexpr auto kOffLoop = [](void* user) { static_cast<Impl*>(user)->threadExit("loop"); };
    m.loop->start(kOnLoop, kOffLoop, &m);
    m.thread_report += applyThreadSettings(m.loop->nativeHandle(), "loop", m.config.loop_thread);
  }
  m.output_thread = std::thread([&m] { m.outputLoop(); });
  m.tracker_thread = std::thread([&m] { m.trackerLoop(); });
  m.camera_thread = std::thread([&m] { m.cameraLoop(); });
  m.thread_report += applyThreadSettings(m.camera_thread.native_handle(), "camera", m.config.camera_thread);
  m.thread_report += applyThreadSettings(m.tracker_thread.native_handle(), "tracker", m.config.tracker_thread);
  if (m.mapper != nullptr) {
    m.thread_report += applyThreadSettings(m.mapper->nativeHandle(), "mapper", m.config.mapper_thread);
  }
  m.thread_report += applyThreadSettings(m.output_thread.native_handle(), "output", m.config.output_thread);
  return Status::ok();
}

void Pipeline::requestStop() noexcept {
  if (impl_) impl_->stop_requested.store(true, std::memory_order_release);
}

Status Pipeline::wait() {
  Impl& m = *impl_;
  if (!m.config.threaded) return m.camera_status;
  if (m.camera_thread.joinable()) m.camera_thread.join();
  if (m.tracker_thread.joinable()) m.tracker_thread.join();
  if (m.mapper != nullptr) m.mapper->stop();
  if (m.loop != nullptr) m.loop->stop();
  if (m.output_thread.joinable()) m.output_thread.join();
  m.running.store(false);
  return m.camera_status;
}

bool Pipeline::running() const noexcept { return impl_ && impl_->running.load(); }

const PerfRegistry& Pipeline::perf() const { return impl_->perf; }

std::string Pipeline::threadReport() const { return impl_->thread_report; }

const odometry::Odometry& Pipeline::odometry() const { return impl_->odometry; }

int Pipeline::loopCorrections() const {
  return impl_->loop ? static_cast<int>(impl_->loop->correction().generation) : 0;
}

void Pipeline::printSummary(std::FILE* out) const {
  const PipelineCounters& c = counters_;
  const auto v = [](const std::atomic<std::uint64_t>& a) { return static_cast<unsigned long long>(a.load()); };
  std::fprintf(out,
               "pipeline: %llu frames captured, %llu processed, %llu tracked (a pose output), %llu skipped "
               "(unreadable), dropped: %llu stale, %llu no free slot, %llu by the camera; %llu camera errors; %llu "
               "poses dropped; mapper: %llu frames not taken (%llu keyframes unseeded)\n",
               v(c.frames_captured), v(c.frames_processed), v(c.frames_tracked), v(c.frames_skipped),
               v(c.frames_dropped_stale), v(c.frames_dropped_no_slot), v(c.camera_gaps), v(c.camera_errors),
               v(c.poses_dropped), v(c.mapper_jobs_dropped), v(c.keyframes_refused));
  const PerfStats lat = impl_->c_latency->stats();
  std::fprintf(out, "pipeline: capture-to-pose latency p50 %.3f ms, p99 %.3f ms, max %.3f ms (%llu frames)\n",
               1e-6 * static_cast<double>(lat.p50_ns), 1e-6 * static_cast<double>(lat.p99_ns),
               1e-6 * static_cast<double>(lat.max_ns), static_cast<unsigned long long>(lat.count));
  impl_->perf.printSummary(out);
}

}  // namespace flyvo::pipeline
