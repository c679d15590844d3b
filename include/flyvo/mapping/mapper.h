#pragma once
// The mapper stage: the depth filter behind a link the tracker talks to, so the same tracker
// runs with the filter on its own thread (ThreadedMapperLink, the pipeline's threaded run) or
// inline (SyncMapperLink, deterministic, the sequential run). Whoever composes the run builds
// the one link, and with it the run's one depth filter; the tracker borrows it.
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
#include "flyvo/core/frame_id.h"
#include "flyvo/core/perf.h"
#include "flyvo/core/spsc_ring.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/mapping/depth_filter.h"
#include "flyvo/vision/pyramid.h"

namespace flyvo::mapping {

// Relocalisation answers carry their 2-D/3-D inliers so the tracker can rebuild a map in the
// same world frame and at the same scale around the recovered pose.
inline constexpr int kMaxRelocPoints = 160;

struct RelocMsg {
  FrameId frame_id;     // the frame the request was made with
  FrameId keyframe_id;  // the keyframe it matched (none on failure)
  double q_w_c[4];      // w, x, y, z
  double p_w_c[3];
  std::int32_t n_points;
  std::int32_t inliers;
  bool success;
  float px[kMaxRelocPoints][2];    // level-0 pixels of the tracker's camera in the request frame
  double p_w[kMaxRelocPoints][3];  // their world points
};

// What the mapper needs from a relocaliser (implemented by reloc::Relocaliser's adapter), so
// the mapping library does not depend on the BoW code. Called on the mapper's thread only.
class RelocaliserPort {
 public:
  virtual ~RelocaliserPort() = default;
  // A keyframe of the map: its level-0 image (the tracker's camera), pose and the map points it observes.
  virtual void addKeyframe(FrameId keyframe_id, const ImageView8& img, const SE3& T_w_c,
                           std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w) = 0;
  // The world changed (re-initialisation): every keyframe so far is of no use.
  virtual void clear() = 0;
  // Fills `out` (success, pose, inlier points) for a frame of the current world.
  virtual void relocalise(const ImageView8& img, RelocMsg* out) = 0;
};

struct MapperJob {
  FrameId frame_id{0};
  std::uint32_t world = 0;     // the tracker's world frame (raised by re-initialisation)
  bool relocalise = false;     // lost: look this frame up in the keyframe database
  FrameId min_keyframe_id{0};  // seeds of keyframes before this one belong to an old map
  SE3 T_w_c;
  vision::ImagePyramid pyramid;  // the frame as the tracker sees it; copied in by the tracker
  // Instead of the copy, a borrow of the tracker's pyramid, for links whose submit() runs the
  // job before it returns (MapperLink::runsInSubmit()): the frame is alive and unchanged for
  // that call. Null: `pyramid` holds the frame.
  const vision::ImagePyramid* borrowed_pyramid = nullptr;
  const vision::ImagePyramid& frame() const { return borrowed_pyramid != nullptr ? *borrowed_pyramid : pyramid; }
  bool is_keyframe = false;
  // Keyframe only: where to start seeds, and the scene depth the keyframe sees (m).
  std::vector<SeedPixel> seed_px;  // capacity fixed at configure
  int n_seeds = 0;
  double depth_mean = 0.0;
  double depth_min = 0.0;
  // Keyframe only: the frame ids of the keyframes the tracker's map holds, this one included
  // (the window changes only when a keyframe is added); the mapper drops the seeds of the
  // others. -1: not given, nothing is dropped.
  std::vector<FrameId> keyframe_ids;  // capacity fixed at configure (max_keyframes)
  int n_keyframe_ids = -1;
  // Keyframe only: the map points it observes (for the relocaliser's database).
  std::vector<Eigen::Vector2f> kf_px;  // capacity fixed at configure
  std::vector<Eigen::Vector3d> kf_pw;
  int n_kf_points = 0;
};

// Mapper -> tracker: a converged seed as a map point of its reference keyframe.
struct ConvergedMsg {
  double p_w[3];
  FrameId ref_keyframe_id;
  float px_ref[2];
  std::int32_t level;
};

struct MapperConfig {
  DepthFilterConfig depth_filter;
  int max_seeds_per_keyframe = 300;  // SeedPixel capacity of a job
  int max_converged_per_job = 100;
  int job_slots = 3;                              // threaded link only (>= 1)
  int converged_ring = 1024;                      // threaded link only
  int width = 0, height = 0, pyramid_levels = 0;  // of the frames (set by the tracker)
  int max_points_per_keyframe = 400;
  int max_keyframes = 10;  // the tracker's keyframe window (MapperJob::keyframe_ids capacity)

  Status validate() const;
};

// The stage itself: one job at a time, on whichever thread the link uses.
class Mapper {
 public:
  static Result<Mapper> create(const MapperConfig& config, const CameraModel& camera);
  Mapper(Mapper&&) = default;
  Mapper& operator=(Mapper&&) = default;

  // Updates the seeds with the frame, then seeds the keyframe. Writes converged points into
  // `out` (as many as fit; the rest stay in the filter for the next job). Returns how many.
  // A relocalisation request fills *reloc (when non-null) and does nothing else.
  int process(const MapperJob& job, std::span<ConvergedMsg> out, RelocMsg* reloc = nullptr);
  const DepthFilter& filter() const { return filter_; }
  // Borrowed; set before the first job. nullptr: keyframes are not indexed, requests fail.
  void setRelocaliser(RelocaliserPort* reloc) { reloc_ = reloc; }

 private:
  explicit Mapper(DepthFilter filter, const MapperConfig& config);

  DepthFilter filter_;
  MapperConfig config_;
  FrameId min_keyframe_id_{0};
  std::uint32_t world_ = 0;
  RelocaliserPort* reloc_ = nullptr;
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
  // The answer to a relocalisation job, once (false while none is waiting).
  virtual bool pollReloc(RelocMsg* out) = 0;
  // The relocaliser the mapper consults (before the first job).
  virtual void setRelocaliser(RelocaliserPort* reloc) = 0;
  // True when submit() has processed the job by the time it returns, so the job may borrow
  // the caller's images (MapperJob::borrowed_pyramid) instead of copying them.
  virtual bool runsInSubmit() const = 0;
};

// Runs the mapper inside submit(): single thread, deterministic.
class SyncMapperLink final : public MapperLink {
 public:
  static Result<std::unique_ptr<SyncMapperLink>> create(const MapperConfig& config, const CameraModel& camera);
  MapperJob* acquire() override;
  void submit(MapperJob* job) override;
  int poll(std::span<ConvergedMsg> out) override;
  int activeSeeds() const override { return mapper_.filter().size(); }
  MapperLinkStats stats() const override { return stats_; }
  bool pollReloc(RelocMsg* out) override;
  void setRelocaliser(RelocaliserPort* reloc) override { mapper_.setRelocaliser(reloc); }
  bool runsInSubmit() const override { return true; }
  const Mapper& mapper() const { return mapper_; }

 private:
  SyncMapperLink(Mapper mapper, const MapperConfig& config);
  Mapper mapper_;
  MapperJob job_;
  bool job_out_ = false;
  std::vector<ConvergedMsg> pending_;
  int n_pending_ = 0;
  MapperLinkStats stats_;
  std::unique_ptr<RelocMsg> reloc_;
  bool reloc_ready_ = false;
};

// Runs the mapper on its own thread; lock-free rings between it and the tracker.
class ThreadedMapperLink final : public MapperLink {
 public:
  static Result<std::unique_ptr<ThreadedMapperLink>> create(const MapperConfig& config, const CameraModel& camera);
  // Bytes create() allocates for `config` besides the depth filter (DepthFilter::bytes): the
  // job slots with their frames' pyramids, and the rings.
  static std::size_t bytes(const MapperConfig& config);
  ~ThreadedMapperLink() override;

  // `on_start` and `on_exit` (may be null) run first and last on the mapper thread (naming,
  // real-time settings, tests). `update_counter` (may be null) times each job.
  Status start(void (*on_start)(void*), void (*on_exit)(void*), void* user, PerfCounter* update_counter);
  // Processes what was submitted, then joins.
  void stop();
  // The mapper thread, for the caller's real-time settings; valid between start() and stop().
  std::thread::native_handle_type nativeHandle() { return thread_.native_handle(); }

  MapperJob* acquire() override;
  void submit(MapperJob* job) override;
  int poll(std::span<ConvergedMsg> out) override;
  int activeSeeds() const override { return active_seeds_.load(std::memory_order_relaxed); }
  MapperLinkStats stats() const override;
  bool pollReloc(RelocMsg* out) override { return reloc_ring_.try_pop(*out); }
  void setRelocaliser(RelocaliserPort* reloc) override { mapper_.setRelocaliser(reloc); }
  bool runsInSubmit() const override { return false; }

 private:
  ThreadedMapperLink(Mapper mapper, const MapperConfig& config);
  void run();

  Mapper mapper_;
  std::vector<MapperJob> slots_;
  DynamicSpscRing<std::int32_t> jobs_;       // tracker -> mapper
  DynamicSpscRing<std::int32_t> free_;       // mapper -> tracker
  DynamicSpscRing<ConvergedMsg> converged_;  // mapper -> tracker
  DynamicSpscRing<RelocMsg> reloc_ring_{2};  // mapper -> tracker
  std::vector<ConvergedMsg> out_;
  std::unique_ptr<RelocMsg> reloc_out_;
  std::atomic<std::uint32_t> doorbell_{0};
  std::atomic<bool> stop_{false};
  std::atomic<int> active_seeds_{0};
  std::atomic<std::uint64_t> submitted_{0}, skipped_{0}, dropped_{0};
  PerfCounter* update_counter_ = nullptr;
  void (*on_start_)(void*) = nullptr;
  void (*on_exit_)(void*) = nullptr;
  void* on_start_user_ = nullptr;
  std::thread thread_;
};

}  // namespace flyvo::mapping
