#pragma once
// Images as flyvo passes them around: a non-owning view (pointer, size, stride) and an owning
// buffer that is allocated once and then reused. Views are borrows: valid only while the
// buffer they point into is neither freed nor requeued.

#include <cstddef>
#include <cstdint>
#include <vector>

namespace flyvo {

template <typename Pixel>
struct ImageViewT {
  Pixel* data = nullptr;
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride = 0;  // in pixels, >= width

  bool empty() const { return data == nullptr || width <= 0 || height <= 0; }
  Pixel* row(int y) const { return data + y * stride; }
  Pixel& at(int x, int y) const { return data[y * stride + x]; }
  // A view of the same pixels that cannot be written through.
  ImageViewT<const Pixel> asConst() const { return {data, width, height, stride}; }
};

using ImageView8 = ImageViewT<const std::uint8_t>;
using MutableImageView8 = ImageViewT<std::uint8_t>;
using ImageView16 = ImageViewT<const std::uint16_t>;

// An owned, tightly packed image. resize() is the only call that may allocate, and it only
// does so when the new size exceeds the capacity already held.
template <typename Pixel>
class ImageT {
 public:
  ImageT() = default;
  ImageT(int width, int height) { resize(width, height); }

  void resize(int width, int height) {
    width_ = width;
    height_ = height;
    pixels_.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  }
  int width() const { return width_; }
  int height() const { return height_; }
  Pixel* data() { return pixels_.data(); }
  const Pixel* data() const { return pixels_.data(); }

  ImageViewT<Pixel> view() { return {pixels_.data(), width_, height_, width_}; }
  ImageViewT<const Pixel> view() const { return {pixels_.data(), width_, height_, width_}; }

 private:
  std::vector<Pixel> pixels_;
  int width_ = 0;
  int height_ = 0;
};

using Image8 = ImageT<std::uint8_t>;
using Image16 = ImageT<std::uint16_t>;

}  // namespace flyvo
