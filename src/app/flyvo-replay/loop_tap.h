#pragma once
// flyvo-replay's loop closure: the mapper's keyframes go to the relocaliser as before and are
// kept for the loop closer, which runs after the frame on the replay's own thread, once per
// keyframe and in order, so that a replay stays deterministic.

#include <cstdint>
#include <vector>

#include "flyvo/frontend/tracker.h"
#include "flyvo/loop/loop_closure.h"
#include "flyvo/mapping/mapper.h"
#include "flyvo/reloc/map_relocaliser.h"

namespace flyvo::app {

class LoopTap final : public mapping::RelocaliserPort {
 public:
  // Borrows both; `max_points` bounds the points kept of a keyframe.
  LoopTap(reloc::MapRelocaliser* relocaliser, loop::LoopCloser* closer, int max_points);

  void addKeyframe(FrameId keyframe_id, const ImageView8& img, const SE3& T_w_c, std::span<const Eigen::Vector2f> px,
                   std::span<const Eigen::Vector3d> p_w) override;
  void clear() override;
  void relocalise(const ImageView8& img, mapping::RelocMsg* out) override;

  // After the odometry's frame: the keyframe it made (if any) through the loop closer. True
  // when one ran; *out is its answer. The image the mapper saw is the tracker's current frame,
  // alive until the next frame.
  bool afterFrame(const frontend::FrameResult& frame, loop::LoopResult* out);

 private:
  reloc::MapRelocaliser* relocaliser_;
  loop::LoopCloser* closer_;
  bool pending_ = false;
  FrameId id_;
  ImageView8 img_;
  SE3 T_w_c_;
  std::vector<Eigen::Vector2f> px_;
  std::vector<Eigen::Vector3d> p_w_;
  std::size_t n_ = 0;
};

}  // namespace flyvo::app
