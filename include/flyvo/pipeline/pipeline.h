#pragma once
// The real-time pipeline: four threads (five with loop closure) joined only by single-producer/single-consumer rings of
// small POD messages (see ../shared/DESIGN.md).
//
//   camera  --FrameMsg-->  tracker  --PoseMsg-->  output (PoseSinks: TUM log, MAVLink)
//     ^  frame slots back    |   ^
//     +----------------------+   | converged points, relocalisation results
//                        mapper jobs  (keyframes, frames for the depth filter)
//                                v   |
//                               mapper  --keyframes-->  loop (detection, Sim(3) verification,
//                                                         pose graph; its correction goes back
//                                                         to the tracker through a sequence lock)
//
// Every buffer (frame slots, pyramids, seeds, keyframes, points, messages) is sized from the
// configuration by create(); after start() no stage allocates. When the tracker falls behind
// the newest frame wins and the older ones are dropped and counted. A full pool or ring is
// never silent: each refusal has a counter in PipelineCounters.
//
// Threaded mode runs the stages on their own threads. Sequential mode (for tests) runs camera,
// tracker, mapper and output in turn on the caller's thread, deterministically: the same
// frames give the same poses bit for bit.

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/perf.h"
#include "flyvo/core/status.h"
#include "flyvo/hal/camera.h"
#include "flyvo/loop/loop_closure.h"
#include "flyvo/odometry/odometry.h"
#include "flyvo/output/pose_sink.h"
#include "flyvo/reloc/relocaliser.h"

namespace flyvo::pipeline {

// Real-time settings of one thread. Refused settings are reported once and ignored.
struct ThreadSettings {
  int fifo_priority = 0;  // SCHED_FIFO priority 1..99; 0 = leave the default scheduler
  int cpu = -1;           // pin to this CPU; -1 = no affinity
};

struct PipelineConfig {
  odometry::OdometryConfig odometry;
  // Relocalisation on the mapper thread: the BoW vocabulary file ("" = off) and its settings.
  std::string vocabulary_path;
  reloc::RelocaliserConfig relocaliser;
  // Loop closure (needs the vocabulary): detection, verification and the pose graph.
  loop::LoopClosureConfig loop_closure;
  int frame_slots = 4;   // camera -> tracker frames in flight (>= 2)
  int pose_ring = 256;   // tracker -> output messages
  int mapper_slots = 3;  // frames the mapper may hold (pyramid copies)
  bool threaded = true;
  // Offline replay at full speed: the camera waits for a free slot instead of dropping, and
  // the tracker takes every frame in order (no latest-wins). Off for live cameras.
  bool lossless = false;
  double flush_period_s = 1.0;  // sinks' flush() period
  ThreadSettings camera_thread, tracker_thread, mapper_thread, output_thread, loop_thread;
  // Called first on each pipeline thread with its name ("camera", "tracker", "mapper",
  // "output"); for instrumentation and tests. May be null.
  void (*on_thread_start)(const char* name, void* user) = nullptr;
  // Called last on each pipeline thread, after its final message and before the thread's
  // own teardown (thread-local destructors, which may allocate). May be null.
  void (*on_thread_exit)(const char* name, void* user) = nullptr;
  void* on_thread_start_user = nullptr;  // passed to both hooks

  Status validate() const;
};

// Monotonic counts since start(); readable from any thread.
struct PipelineCounters {
  std::atomic<std::uint64_t> frames_captured{0};
  std::atomic<std::uint64_t> frames_processed{0};        // through the tracker
  std::atomic<std::uint64_t> frames_tracked{0};          // processed with a pose output
  std::atomic<std::uint64_t> frames_skipped{0};          // unreadable: the camera left them out
  std::atomic<std::uint64_t> frames_dropped_stale{0};    // newer frame waiting: skipped
  std::atomic<std::uint64_t> frames_dropped_no_slot{0};  // camera found no free slot
  std::atomic<std::uint64_t> camera_gaps{0};             // frames the device itself dropped
  std::atomic<std::uint64_t> poses_dropped{0};           // pose ring full
  std::atomic<std::uint64_t> mapper_jobs_dropped{0};     // mapper behind: frame not given to it
  std::atomic<std::uint64_t> keyframes_refused{0};       // mapper behind at a keyframe
  std::atomic<std::uint64_t> camera_errors{0};
};

class Pipeline {
 public:
  // Borrows `camera` (configured, not started) for the pipeline's lifetime. `cam` is the
  // calibration of the frames the camera delivers.
  static Result<std::unique_ptr<Pipeline>> create(const PipelineConfig& config, hal::Camera& camera,
                                                  const CameraModel& cam);
  ~Pipeline();

  // Before start(). Borrowed; called on the output thread.
  void addSink(output::PoseSink* sink);

  // Threaded: starts the threads and returns. Sequential: runs the whole stream on the
  // calling thread and returns at its end (or after requestStop() from a sink or signal).
  Status start();
  // Async-signal-safe: sets a flag the stages poll.
  void requestStop() noexcept;
  // Threaded: waits until the camera reports end of stream or a stop was requested, then stops
  // the camera, drains the rings (every captured frame is either tracked or counted as
  // dropped; every pose reaches the sinks), flushes the sinks and joins. Returns the camera's
  // error if it failed (a vanished device), else ok.
  Status wait();
  bool running() const noexcept;

  const PipelineCounters& counters() const { return counters_; }
  // Stage counters: capture, pyramid/alignment/reprojection/pose/structure (tracker),
  // mapper_update, output, latency (capture to pose).
  const PerfRegistry& perf() const;
  // Messages about refused real-time settings, one line each (empty when all were applied).
  std::string threadReport() const;
  void printSummary(std::FILE* out) const;
  // The odometry the tracker thread runs; read it only after wait() (or in sequential mode).
  const odometry::Odometry& odometry() const;
  // Loop corrections published so far (0 without loop closure); read it after wait().
  int loopCorrections() const;

 private:
  Pipeline();
  struct Impl;
  std::unique_ptr<Impl> impl_;
  PipelineCounters counters_;
};

}  // namespace flyvo::pipeline
