#pragma once
// Resampling of a distorted camera's image to a pinhole image with the same intrinsics, so the
// front end keeps its pinhole fast path (projection and Jacobians in closed form) for every
// camera model. configure() precomputes, per pinhole pixel, where it falls in the distorted
// image (CameraModel::project); apply() is then a bilinear lookup that allocates nothing.
//
// For the barrel distortion of EuRoC/UZH radtan cameras every pinhole pixel has a source
// inside the image, so nothing is lost but the outer rim of the field of view. Pixels with no
// source (a fisheye's rim) are written as 0; the FAST detector and the patch checks skip them
// as they skip any flat area.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"

namespace flyvo::vision {

class Undistorter {
 public:
  // Allocates the maps (two floats and 8 bytes of taps per pixel) when `cam` has distortion; a pinhole camera
  // makes the undistorter inactive and apply() must not be called.
  Status configure(const CameraModel& cam);
  bool active() const { return active_; }
  // The camera of the images apply() writes: `cam` with the distortion removed.
  const CameraModel& pinhole() const { return pinhole_; }
  const CameraModel& distorted() const { return distorted_; }

  // in: the distorted image; out: pinhole image of the same size. No allocation.
  void apply(const ImageView8& in, const MutableImageView8& out) const;
  // Pixel of the distorted image seen at pinhole pixel px (nearest map entry); false when px
  // is outside the image or has no source.
  bool distortedPixel(const Eigen::Vector2f& px, Eigen::Vector2f* src) const;
  // Pinhole pixel of a distorted-image pixel (through unproject); false when it has none in
  // front of the camera.
  bool pinholePixel(const Eigen::Vector2f& src, Eigen::Vector2f* px) const;

 private:
  bool active_ = false;
  CameraModel distorted_;
  CameraModel pinhole_;
  std::vector<float> map_u_;  // row-major, width x height; < 0 where there is no source
  std::vector<float> map_v_;
  // The same map as apply() reads it (vision::remapBilinear10): top-left source tap (x0, y0)
  // and 10-bit fractions per pixel, so the per-frame loop is integer arithmetic. Pixels with
  // no source read tap (0, 0) and are then cleared through zero_runs_.
  std::vector<std::int16_t> tap_xy_;   // x0, y0 per pixel
  std::vector<std::uint16_t> tap_fx_;  // 0..1024
  std::vector<std::uint16_t> tap_fy_;
  struct ZeroRun {
    int v, u_begin, u_end;
  };
  std::vector<ZeroRun> zero_runs_;  // row, [u_begin, u_end) with no source
};

}  // namespace flyvo::vision
