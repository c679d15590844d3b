#include "flyvo/vision/pyramid.h"

#include "flyvo/vision/kernels.h"

#include <cstring>
#include <string>
#include <utility>

namespace flyvo::vision {

Status ImagePyramid::configure(int width, int height, int levels) {
  if (levels < 1 || levels > kMaxLevels) {
    return {Errc::kInvalid, "ImagePyramid: levels = " + std::to_string(levels) + ", must be in [1, " +
                                std::to_string(kMaxLevels) + "]"};
  }
  if ((width >> (levels - 1)) < 8 || (height >> (levels - 1)) < 8) {
    return {Errc::kInvalid, "ImagePyramid: " + std::to_string(width) + "x" + std::to_string(height) +
                                " is too small for " + std::to_string(levels) + " levels (coarsest must be >= 8x8)"};
  }
  int w = width;
  int h = height;
  for (int i = 0; i < levels; ++i) {
    images_[static_cast<std::size_t>(i)].resize(w, h);
    w /= 2;
    h /= 2;
  }
  levels_ = levels;
  return Status::ok();
}

std::size_t ImagePyramid::bytes(int width, int height, int levels) {
  std::size_t total = 0;
  for (int i = 0; i < levels; ++i) {
    total += static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
    width /= 2;
    height /= 2;
  }
  return total;
}

void ImagePyramid::halfSample(const ImageView8& src, const MutableImageView8& dst) {
  vision::halfSample(src.data, src.stride, dst.data, dst.stride, dst.width, dst.height);
}

Status ImagePyramid::build(const ImageView8& img) {
  if (levels_ == 0) return {Errc::kInvalid, "ImagePyramid::build: not configured"};
  Image8& base = images_[0];
  if (img.empty() || img.width != base.width() || img.height != base.height()) {
    return {Errc::kInvalid, "ImagePyramid::build: image is " + std::to_string(img.width) + "x" +
                                std::to_string(img.height) + ", configured for " + std::to_string(base.width()) + "x" +
                                std::to_string(base.height())};
  }
  for (int y = 0; y < img.height; ++y) {
    std::memcpy(base.data() + static_cast<std::ptrdiff_t>(y) * base.width(), img.row(y),
                static_cast<std::size_t>(img.width));
  }
  for (int i = 1; i < levels_; ++i) {
    halfSample(std::as_const(images_[static_cast<std::size_t>(i - 1)]).view(),
               images_[static_cast<std::size_t>(i)].view());
  }
  return Status::ok();
}

Status ImagePyramid::copyFrom(const ImagePyramid& other) {
  if (other.levels_ != levels_ || other.width() != width() || other.height() != height()) {
    return {Errc::kInvalid, "ImagePyramid::copyFrom: configurations differ"};
  }
  for (int i = 0; i < levels_; ++i) {
    const auto k = static_cast<std::size_t>(i);
    std::memcpy(images_[k].data(), other.images_[k].data(),
                static_cast<std::size_t>(images_[k].width()) * static_cast<std::size_t>(images_[k].height()));
  }
  return Status::ok();
}

}  // namespace flyvo::vision
