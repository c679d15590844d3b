#pragma once
// The mapper stage: the depth filter behind a link the tracker talks to, so the same tracker
// runs with the filter on its own thread (ThreadedMapperLink, the pipeline) or inline
// (SyncMapperLink, deterministic, the default).
//
//   tracker --MapperJob (slot index)--> mapper --ConvergedMsg--> tracker
//           <--------- free slots ---------
//
// A job is a preallocated slot: a copy of the frame's pyramid, its pose, and for a keyframe the
// corners to seed. The tracker fills a slot it acquired and submits it; the mapper updates the
// seeds with the frame, starts the keyframe's seeds and hands converged seeds back as small POD
// messages. The tracker stays the only writer of its map: converged points are inserted by the
// tracker when it polls them.
//
// Worlds change on re-initialisation: every job carries the first keyframe id of the current
// map (min_keyframe_id), and the mapper drops seeds of older keyframes before using the job.
// Keyframe ids are frame ids, which never repeat.
//
// Back-pressure is explicit: no free slot means the frame is not given to the mapper
// (counted by the tracker as a dropped mapper job, or a refused keyframe seeding); a full
// converged ring drops the point and counts it.

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <thread>
#include <vector>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/perf.h"
#include "flyvo/core/spsc_ring.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/mapping/depth_filter.h"
#include "flyvo/vision/pyramid.h"

namespace flyvo::mapping {

struct MapperJob {
  std::int64_t frame_id = 0;
  std::int64_t min_keyframe_id = 0;  // seeds of keyframes before this one belong to an old map
  SE3 T_w_c;
  vision::ImagePyramid pyramid;      // the frame, pinhole; copied in by the tracker
  bool is_keyframe = false;
  // Keyframe only: where to start seeds, and the scene depth the keyframe sees (m).
  std::vector<SeedPixel> seed_px;    // capacity fixed at configure
  int n_seeds = 0;
  double depth_mean = 0.0;
  double depth_min = 0.0;
};

// Mapper -> tracker: a converged seed as a map point of its reference keyframe.
struct ConvergedMsg {
  double p_w[3];
  std::int64_t ref_keyframe_id;
  float px_ref[2];
  std::int32_t level;
};

struct MapperConfig {
  DepthFilterConfig depth_filter;
  int max_seeds_per_keyframe = 300;  // SeedPixel capacity of a job
  int max_converged_per_job = 100;
  int job_slots = 3;                 // threaded link only (>= 1)
  int converged_ring = 1024;         // threaded link only
  int width = 0, height = 0, pyramid_levels = 0;  // of the frames (set by the tracker)

  Status validate() const;
};

// The stage itself: one job at a time, on whichever thread the link uses.
class Mapper {
 public:
  static Result<Mapper> create(const MapperConfig& config, const CameraModel& pinhole);
  Mapper(Mapper&&) = default;
  Mapper& operator=(Mapper&&) = default;

  // Updates the seeds with the frame, then seeds the keyframe. Writes converged points into
  // `out` (as many as fit; the rest stay in the filter for the next job). Returns how many.
  int process(const MapperJob& job, std::span<ConvergedMsg> out);
  const DepthFilter& filter() const { return filter_; }

 private:
  explicit Mapper(DepthFilter filter, const MapperConfig& config);

  DepthFilter filter_;
  MapperConfig config_;
  std::int64_t min_keyframe_id_ = 0;
  std::vector<ConvergedPoint> converged_;
  std::vector<ImageView8> levels_;
};

struct MapperLinkStats {
  std::uint64_t jobs_submitted = 0;
  std::uint64_t jobs_skipped_stale = 0;  // the mapper was behind: only the newest frame updated
  std::uint64_t converged_dropped = 0;   // converged ring full
};

// The tracker's side of the mapper. Called from one thread (the tracker's).
class MapperLink {
 public:
  virtual ~MapperLink() = default;
  // A free job slot, or nullptr when the mapper holds them all.
  virtual MapperJob* acquire() = 0;
  // Hands a slot from acquire() to the mapper.
  virtual void submit(MapperJob* job) = 0;
  // Converged points since the last poll (as many as fit in `out`).
  virtual int poll(std::span<ConvergedMsg> out) = 0;
  // Seeds alive in the filter (read by the tracker to skip work when there are none).
  virtual int activeSeeds() const = 0;
  virtual MapperLinkStats stats() const = 0;
};

// Runs the mapper inside submit(): single thread, deterministic.
class SyncMapperLink final : public MapperLink {
 public:
  static Result<std::unique_ptr<SyncMapperLink>> create(const MapperConfig& config, const CameraModel& pinhole);
  MapperJob* acquire() override;
  void submit(MapperJob* job) override;
  int poll(std::span<ConvergedMsg> out) override;
  int activeSeeds() const override { return mapper_.filter().size(); }
  MapperLinkStats stats() const override { return stats_; }
  const Mapper& mapper() const { return mapper_; }

 private:
  SyncMapperLink(Mapper mapper, const MapperConfig& config);
  Mapper mapper_;
  MapperJob job_;
  bool job_out_ = false;
  std::vector<ConvergedMsg> pending_;
  int n_pending_ = 0;
  MapperLinkStats stats_;
};

// Runs the mapper on its own thread; lock-free rings between it and the tracker.
class ThreadedMapperLink final : public MapperLink {
 public:
  static Result<std::unique_ptr<ThreadedMapperLink>> create(const MapperConfig& config, const CameraModel& pinhole);
  ~ThreadedMapperLink() override;

  // `on_start` (may be null) runs first on the mapper thread (naming, real-time settings, tests).
  // `update_counter` (may be null) times each job.
  Status start(void (*on_start)(void*), void* user, PerfCounter* update_counter);
  // Processes what was submitted, then joins.
  void stop();

  MapperJob* acquire() override;
  void submit(MapperJob* job) override;
  int poll(std::span<ConvergedMsg> out) override;
  int activeSeeds() const override { return active_seeds_.load(std::memory_order_relaxed); }
  MapperLinkStats stats() const override;

 private:
  ThreadedMapperLink(Mapper mapper, const MapperConfig& config);
  void run();

  Mapper mapper_;
  std::vector<MapperJob> slots_;
  DynamicSpscRing<std::int32_t> jobs_;       // tracker -> mapper
  DynamicSpscRing<std::int32_t> free_;       // mapper -> tracker
  DynamicSpscRing<ConvergedMsg> converged_;  // mapper -> tracker
  std::vector<ConvergedMsg> out_;
  std::atomic<std::uint32_t> doorbell_{0};
  std::atomic<bool> stop_{false};
  std::atomic<int> active_seeds_{0};
  std::atomic<std::uint64_t> submitted_{0}, skipped_{0}, dropped_{0};
  PerfCounter* update_counter_ = nullptr;
  void (*on_start_)(void*) = nullptr;
  void* on_start_user_ = nullptr;
  std::thread thread_;
};

}  // namespace flyvo::mapping
