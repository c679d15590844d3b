#pragma once
// A known stream of output::PoseMsg for the sink tests: a downward camera flying a climbing,
// yawing arc at 70 Hz, with a lost stretch and a world-frame reset in it.

#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "flyvo/output/pose_sink.h"

namespace flyvo::testsupport {

inline constexpr std::int64_t kStreamT0Ns = 1'600'000'000'000'000'000;
inline constexpr std::int64_t kStreamDtNs = 14'285'714;  // 70 Hz

struct PoseStreamOptions {
  int frames = 210;
  int lost_from = -1;  // frames [lost_from, lost_to) have no pose
  int lost_to = -1;
  int reset_at = -1;  // from this frame on, reset_counter is 1
};

inline SE3 streamPose(int k) {
  const double t = k / 70.0;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.4 * t, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(0.05 * std::sin(2.0 * t), Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d p(1.5 * std::sin(0.5 * t), 0.8 * t, -0.2 * t + 0.1 * std::cos(t));
  return SE3(R, p);
}

inline std::vector<output::PoseMsg> makePoseStream(const PoseStreamOptions& o) {
  std::vector<output::PoseMsg> out;
  for (int k = 0; k < o.frames; ++k) {
    output::PoseMsg m;
    m.frame_id = static_cast<std::uint64_t>(k + 1);
    m.sequence = static_cast<std::uint64_t>(k);
    m.t_ns = kStreamT0Ns + k * kStreamDtNs;
    m.t_received_ns = 5'000'000'000 + k * kStreamDtNs;
    m.t_pose_ns = m.t_received_ns + 3'000'000;
    const bool lost = k >= o.lost_from && k < o.lost_to;
    m.pose_valid = !lost;
    m.state = static_cast<std::uint8_t>(lost ? output::PoseState::kLost : output::PoseState::kTracking);
    m.reset_counter = static_cast<std::uint8_t>(o.reset_at >= 0 && k >= o.reset_at ? 1 : 0);
    m.quality = lost ? 0.0f : 0.3f + 0.5f * static_cast<float>(k % 10) / 10.0f;
    m.n_inliers = lost ? 0 : 60 + k % 40;
    if (!lost) {
      const SE3 T = streamPose(k);
      const Eigen::Quaterniond& q = T.unitQuaternion();
      m.q_w_c[0] = q.w();
      m.q_w_c[1] = q.x();
      m.q_w_c[2] = q.y();
      m.q_w_c[3] = q.z();
      for (int i = 0; i < 3; ++i) m.p_w_c[i] = T.translation()[i];
    }
    out.push_back(m);
  }
  return out;
}

}  // namespace flyvo::testsupport
