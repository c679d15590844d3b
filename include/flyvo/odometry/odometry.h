#pragma once
// Monocular visual odometry as one object: the two-view initialiser, the tracker and what to do
// after a loss. flyvo-replay runs it on the calling thread; the pipeline runs it on its tracker
// thread, with the depth filter behind a mapping::MapperLink on the mapper thread.
//
//   initialising --(two-view map, or a depth source)--> tracking --(too few inliers)--> lost
//   lost --(relocalised: BoW query + PnP on the mapper, map rebuilt around the recovered
//          pose from the inliers)--> tracking                 (world frame and scale kept)
//   lost --(lost_reinit_frames without relocalising)--> initialising   (new world frame:
//        reset_counter is raised, the old map is dropped)
//
// The initialiser's KLT and RANSAC allocate (OpenCV); so does nothing else once configured.
// Tracking frames allocate nothing. A depth source set on the tracker replaces the initialiser
// (the tracker bootstraps from it).

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/frontend/tracker.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/trajectory.h"
#include "flyvo/initializer/initializer.h"
#include "flyvo/mapping/mapper.h"

namespace flyvo::odometry {

struct OdometryConfig {
  frontend::TrackerConfig tracker;
  initializer::InitializerConfig initializer;
  // Lost for this many frames without recovering: re-initialise with a new map.
  // 0 = never (stay lost; the trajectory stops).
  int lost_reinit_frames = 35;
  // The same with a relocaliser attached: it keeps trying for this long first (a camera
  // blacked out for seconds still comes back into the same map). 0 = never.
  int lost_reinit_frames_with_reloc = 700;

  Status validate() const;
};

struct OdometryResult {
  frontend::FrameResult frame;  // the tracker's view of this frame
  // Set on the frame that completed a two-view initialisation: the reference frame's pose
  // (the world origin), whose timestamp is earlier than this frame's.
  std::optional<StampedPose> init_reference;
  std::uint8_t reset_counter = 0;  // raised every time the world frame changes
  bool initialised_now = false;
  bool relocalised_now = false;  // recovered in the same world (reset_counter unchanged)
  initializer::TwoViewModel init_model = initializer::TwoViewModel::kNone;  // initialised_now: the model chosen
  int init_points = 0;
};

class Odometry {
 public:
  // `mapper` is the depth filter's link (the pipeline's threaded one), built for
  // config.tracker.trackingCamera(cam) and borrowed for the odometry's lifetime. Without one
  // and with tracker.use_depth_filter, the odometry composes an inline mapping::SyncMapperLink
  // of its own (the sequential run).
  Status configure(const OdometryConfig& config, const CameraModel& cam, mapping::MapperLink* mapper = nullptr);
  const OdometryConfig& config() const { return config_; }

  OdometryResult processFrame(const ImageView8& img, std::int64_t t_ns);

  // Lost frames are first looked up by this relocaliser (borrowed; after the tracker's mapper
  // link is set). False without a mapper (use_depth_filter off).
  bool setRelocaliser(mapping::RelocaliserPort* reloc);

  frontend::Tracker& tracker() { return tracker_; }
  const frontend::Tracker& tracker() const { return tracker_; }
  frontend::TrackingState state() const { return tracker_.state(); }
  std::uint8_t resetCounter() const { return reset_counter_; }
  // Why the initialiser has not finished yet (its last step), and the tracker's last refusal
  // of a two-view map (empty if none).
  initializer::InitReason lastInitReason() const { return last_init_reason_; }
  const std::string& lastRefusal() const { return last_refusal_; }
  // The inline link configure() composed (nullptr when it was given one, or without
  // use_depth_filter).
  const mapping::SyncMapperLink* inlineMapper() const { return inline_mapper_.get(); }

 private:
  OdometryConfig config_;
  CameraModel cam_;
  std::unique_ptr<mapping::SyncMapperLink> inline_mapper_;  // outlives tracker_, which borrows it
  frontend::Tracker tracker_;
  std::optional<initializer::Initializer> initializer_;
  std::uint8_t reset_counter_ = 0;
  bool relocaliser_ = false;
  int lost_frames_ = 0;
  initializer::InitReason last_init_reason_ = initializer::InitReason::kNone;
  std::string last_refusal_;
  std::vector<Eigen::Vector2f> init_px_;
  std::vector<Eigen::Vector3d> init_pw_;
};

}  // namespace flyvo::odometry
