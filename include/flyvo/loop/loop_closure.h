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
// Each keyframe becomes a node of the pose graph (pose_graph.h) with an odometry edge to the
// previous one; each accepted loop becomes a loop edge with the verification's information, the
// graph is optimised at once and T_world_odom is the graph's correction at the newest keyframe.
//
// One owner, not thread-safe: the loop thread, or in flyvo-replay the replay's own thread, once
// per keyframe in order (deterministic: the solver is then given no time budget, only its
// iteration cap, so its answer depends on the input alone).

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
#include "flyvo/loop/pose_graph.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::loop {

struct LoopClosureConfig {
  bool enabled = true;
  LoopDetectorConfig detector;
  PoseGraphParams pose_graph;

  Status validate() const;
};

class LoopCloser {
 public:
  // `deterministic`: optimisations run to the iteration cap whatever the time (replays).
  static Result<std::unique_ptr<LoopCloser>> create(const LoopClosureConfig& config, const std::string& vocabulary_path,
                                                    const CameraModel& camera, bool deterministic = false);
  ~LoopCloser();
  LoopCloser(const LoopCloser&) = delete;
  LoopCloser& operator=(const LoopCloser&) = delete;

  // A keyframe of the odometry (see LoopDetector::addKeyframe). Returns the detector's answer;
  // when accepted, the graph has been optimised, T_world_odom() has changed and
  // correctionCount() is raised.
  LoopResult addKeyframe(std::int64_t keyframe_id, std::int64_t t_ns, const ImageView8& img, const SE3& T_odom_c,
                         std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w);
  void clear();  // a new odometry world
  // Solves a small throwaway graph with a loop: the solver's code and the calling thread's
  // heap are resident before the flight, so that memory stays flat during it. Call it on the
  // thread that will optimise.
  void warmUp();

  const Sim3& T_world_odom() const { return T_world_odom_; }
  int correctionCount() const { return corrections_; }
  // The published pose of a camera the odometry has at T_odom_c.
  // Before the first correction it is the odometry's pose itself, bit for bit.
  SE3 publish(const SE3& T_odom_c) const { return corrections_ == 0 ? T_odom_c : T_world_odom_.applyToPose(T_odom_c); }
  const PoseGraph& graph() const { return graph_; }
  const OptimiseSummary& lastOptimisation() const { return last_; }
  const LoopDetector& detector() const { return *detector_; }

 private:
  LoopCloser() = default;

  std::unique_ptr<reloc::Vocabulary> vocabulary_;
  std::unique_ptr<LoopDetector> detector_;
  PoseGraph graph_;
  OptimiseSummary last_;
  Sim3 T_world_odom_;
  int corrections_ = 0;
};

}  // namespace flyvo::loop
