#pragma once
// The loop closer as the odometry's user sees it: keyframes in (the odometry's world, "odom"),
// loops and the correction T_world_odom out.
//
// Correction (VINS-Mono's way): the odometry is never moved. Each accepted loop gives a new
// T_world_odom, a similarity (monocular scale drifts), and the published pose is
// T_world_odom * T_odom_c. The tracker stays the only writer of its map and its pose stays
// smooth; the jump in the published pose at a correction is announced to a flight controller
// by raising reset_counter. ORB-SLAM's way (moving the tracker's window and its depth seeds)
// would need the loop thread to hand a correction into the tracker's and mapper's state at a
// frame boundary, for no better published pose.
//
// Keyframes: a fixed table of max_keyframes (id, time, T_odom_c, the correction in force when
// it came); when full, the oldest keyframe is dropped (the detector's store drops it too).
//
// One owner, not thread-safe: the loop thread, or in flyvo-replay the replay's own thread, once
// per keyframe in order (deterministic).

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/loop/loop_detector.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::loop {

struct LoopClosureConfig {
  bool enabled = true;
  LoopDetectorConfig detector;

  Status validate() const;
};

struct LoopKeyframe {
  std::int64_t id = -1;
  std::int64_t t_ns = 0;
  SE3 T_odom_c;
  Similarity T_world_odom;  // the correction when the keyframe came
};

class LoopCloser {
 public:
  static Result<std::unique_ptr<LoopCloser>> create(const LoopClosureConfig& config, const std::string& vocabulary_path,
                                                    const CameraModel& camera);
  ~LoopCloser();
  LoopCloser(const LoopCloser&) = delete;
  LoopCloser& operator=(const LoopCloser&) = delete;

  // A keyframe of the odometry (see LoopDetector::addKeyframe). Returns the detector's answer;
  // when accepted, T_world_odom() has changed and correctionCount() is raised.
  LoopResult addKeyframe(std::int64_t keyframe_id, std::int64_t t_ns, const ImageView8& img, const SE3& T_odom_c,
                         std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w);
  void clear();  // a new odometry world

  const Similarity& T_world_odom() const { return T_world_odom_; }
  int correctionCount() const { return corrections_; }
  // The published pose of a camera the odometry has at T_odom_c.
  SE3 publish(const SE3& T_odom_c) const { return T_world_odom_.apply(T_odom_c); }
  // The keyframes so far, oldest first, and their corrected poses.
  int keyframeCount() const { return n_; }
  const LoopKeyframe& keyframe(int i) const;
  SE3 correctedPose(int i) const;
  const LoopDetector& detector() const { return *detector_; }

 private:
  LoopCloser() = default;
  int findKeyframe(std::int64_t id) const;

  std::unique_ptr<reloc::Vocabulary> vocabulary_;
  std::unique_ptr<LoopDetector> detector_;
  Similarity T_world_odom_;
  int corrections_ = 0;
  std::vector<LoopKeyframe> keyframes_;  // a ring
  int head_ = 0, n_ = 0;
};

}  // namespace flyvo::loop
