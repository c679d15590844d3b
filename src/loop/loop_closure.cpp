#include "flyvo/loop/loop_closure.h"

#include <cmath>

#include "flyvo/loop/loop_params.h"

namespace flyvo::loop {

Status LoopClosureConfig::validate() const { return config::check(*this, "loop_closure."); }

LoopCloser::~LoopCloser() = default;

Result<std::unique_ptr<LoopCloser>> LoopCloser::create(const LoopClosureConfig& config,
                                                       const std::string& vocabulary_path, const CameraModel& camera,
                                                       bool deterministic) {
  if (Status s = config.validate(); !s) return s;
  auto voc = reloc::Vocabulary::load(vocabulary_path);
  if (!voc)
    return Status(voc.status().code(), "loop closure vocabulary " + vocabulary_path + ": " + voc.status().message());
  std::unique_ptr<LoopCloser> c(new LoopCloser());
  c->vocabulary_ = std::make_unique<reloc::Vocabulary>(std::move(*voc));
  auto d = LoopDetector::create(config.detector, *c->vocabulary_, camera);
  if (!d) return Status(d.status().code(), "loop closure: " + d.status().message());
  c->detector_ = std::move(*d);
  PoseGraphParams gp = config.pose_graph;
  if (deterministic) gp.max_solver_time_s = 3600.0;
  if (Status s = c->graph_.configure(gp); !s) return Status(s.code(), "loop closure: pose graph: " + s.message());
  return c;
}

LoopResult LoopCloser::addKeyframe(std::int64_t keyframe_id, std::int64_t t_ns, const ImageView8& img,
                                   const SE3& T_odom_c, std::span<const Eigen::Vector2f> px,
                                   std::span<const Eigen::Vector3d> p_w) {
  // A keyframe the graph refuses (an id out of order) is not searched either.
  if (!graph_.addKeyframe(FrameId(keyframe_id), t_ns, T_odom_c)) {
    LoopResult r;
    r.query_id = keyframe_id;
    r.reason = "refused by the pose graph";
    return r;
  }
  LoopResult r = detector_->addKeyframe(keyframe_id, t_ns, img, T_odom_c, px, p_w);
  if (!r.accepted) return r;
  if (!graph_.addLoop(FrameId(r.match_id), FrameId(keyframe_id), r.S_mc_qc, r.information)) {
    r.accepted = false;
    r.reason = "match no longer in the pose graph";
    return r;
  }
  auto summary = graph_.optimise();
  if (!summary) {
    r.accepted = false;
    r.reason = "pose graph optimisation failed";
    return r;
  }
  last_ = *summary;
  T_world_odom_ = graph_.correction();
  ++corrections_;
  return r;
}

void LoopCloser::warmUp() {
  PoseGraph g;
  if (!g.configure(graph_.params())) return;
  for (int i = 0; i < 8; ++i) {
    const SE3 T(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ())),
                Eigen::Vector3d(std::cos(0.8 * i), std::sin(0.8 * i), 0.0));
    (void)g.addKeyframe(FrameId(i), i, T);
  }
  (void)g.addLoop(FrameId(0), FrameId(7), Sim3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.1, 0.0, 0.0), 1.01),
                  Matrix7d::Identity());
  (void)g.optimise();
}

void LoopCloser::clear() {
  detector_->clear();
  graph_.clear();
  T_world_odom_ = Sim3();
}

}  // namespace flyvo::loop
