#pragma once
// What the pipeline's output thread hands its sinks: one pose message per processed frame, and
// the sink interface (a TUM log, MAVLink, a team link). The pipeline produces these; the sinks
// depend on this header only, never on the pipeline.

#include <cstdint>

#include "flyvo/geometry/se3.h"

namespace flyvo::output {

// The tracker's state as a sink reads it from PoseMsg::state. The values are the tracker's own
// (frontend::TrackingState; the pipeline checks that they agree), so no sink needs the front end.
enum class PoseState : std::uint8_t { kInitialising = 0, kTracking = 1, kLost = 2 };

// Tracker -> output: one per processed frame. Trivially copyable (ring message).
struct PoseMsg {
  std::uint64_t frame_id = 0;              // tracker's frame counter (1-based)
  std::uint64_t sequence = 0;              // camera's device sequence
  std::int64_t t_ns = 0;                   // image timestamp (sensor clock)
  std::int64_t t_received_ns = 0;          // monotonic: the HAL handed the frame out
  std::int64_t t_pose_ns = 0;              // monotonic: the tracker finished it
  double q_w_c[4] = {1.0, 0.0, 0.0, 0.0};  // w, x, y, z
  double p_w_c[3] = {0.0, 0.0, 0.0};       // camera centre in the world frame, m
  float quality = 0.0f;                    // tracking quality in [0, 1]
  std::int32_t n_inliers = 0;
  std::uint8_t state = 0;          // PoseState
  std::uint8_t reset_counter = 0;  // raised when the world frame changes (re-initialisation)
  bool pose_valid = false;
  bool is_keyframe = false;

  SE3 T_w_c() const;
  void setPose(const SE3& T_w_c);
};

// Receives poses on the output thread, in frame order. onPose() must not block for long and, in
// steady state, must not allocate. flush() is called about once a second and at shutdown.
class PoseSink {
 public:
  virtual ~PoseSink() = default;
  virtual void onPose(const PoseMsg& pose) = 0;
  virtual void flush() {}
};

}  // namespace flyvo::output
