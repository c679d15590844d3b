#include "flyvo/output/pose_sink.h"

#include <type_traits>

namespace flyvo::output {

SE3 PoseMsg::T_w_c() const {
  const Eigen::Quaterniond q(q_w_c[0], q_w_c[1], q_w_c[2], q_w_c[3]);
  return SE3(q.normalized(), Eigen::Vector3d(p_w_c[0], p_w_c[1], p_w_c[2]));
}

void PoseMsg::setPose(const SE3& T_w_c) {
  const Eigen::Quaterniond q = T_w_c.unitQuaternion();
  q_w_c[0] = q.w();
  q_w_c[1] = q.x();
  q_w_c[2] = q.y();
  q_w_c[3] = q.z();
  const Eigen::Vector3d& p = T_w_c.translation();
  p_w_c[0] = p.x();
  p_w_c[1] = p.y();
  p_w_c[2] = p.z();
}

}  // namespace flyvo::output
