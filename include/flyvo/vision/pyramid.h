#pragma once
// A half-sampled image pyramid held in buffers allocated once by configure(); build() copies
// the input into level 0 (so a keyframe can keep its pyramid after the camera buffer is
// requeued) and averages 2x2 blocks for each coarser level. Odd sizes drop the last
// column/row. build() allocates nothing.

#include <array>

#include "flyvo/core/image.h"
#include "flyvo/core/status.h"

namespace flyvo::vision {

class ImagePyramid {
 public:
  static constexpr int kMaxLevels = 6;

  // width x height at level 0, `levels` in [1, kMaxLevels]; the coarsest level must stay at
  // least 8x8 pixels.
  Status configure(int width, int height, int levels);
  // Bytes configure() allocates for these arguments.
  static std::size_t bytes(int width, int height, int levels);

  // Precondition: configured, and img has the configured size.
  Status build(const ImageView8& img);

  // Copies every level of `other`, which must have the same configuration. No allocation.
  Status copyFrom(const ImagePyramid& other);

  int levels() const { return levels_; }
  int width() const { return levels_ > 0 ? images_[0].width() : 0; }
  int height() const { return levels_ > 0 ? images_[0].height() : 0; }
  ImageView8 level(int i) const { return images_[static_cast<std::size_t>(i)].view(); }

  // Half-samples src into dst (dst must be src.width/2 x src.height/2).
  static void halfSample(const ImageView8& src, const MutableImageView8& dst);

 private:
  std::array<Image8, kMaxLevels> images_;
  int levels_ = 0;
};

}  // namespace flyvo::vision
