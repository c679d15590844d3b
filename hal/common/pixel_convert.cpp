#include "flyvo/hal/pixel_convert.h"

#include <algorithm>
#include <cstring>

namespace flyvo::hal {

void copyGray8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, std::uint8_t* dst,
               std::ptrdiff_t dst_stride) {
  if (src_stride == width && dst_stride == width) {
    std::memcpy(dst, src, static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
    return;
  }
  for (int y = 0; y < height; ++y) {
    std::memcpy(dst + y * dst_stride, src + y * src_stride, static_cast<std::size_t>(width));
  }
}

void gray16ToGray8(const std::uint16_t* src, std::ptrdiff_t src_stride, int width, int height, int bits,
                   std::uint8_t* dst, std::ptrdiff_t dst_stride) {
  const int shift = std::clamp(bits, 8, 16) - 8;
  for (int y = 0; y < height; ++y) {
    const std::uint16_t* s = src + y * src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    for (int x = 0; x < width; ++x) {
      const unsigned v = static_cast<unsigned>(s[x]) >> shift;
      d[x] = static_cast<std::uint8_t>(v > 255u ? 255u : v);
    }
  }
}

namespace {
void lumaOf422(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, int luma_offset,
               std::uint8_t* dst, std::ptrdiff_t dst_stride) {
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* s = src + y * src_stride + luma_offset;
    std::uint8_t* d = dst + y * dst_stride;
    for (int x = 0; x < width; ++x) d[x] = s[2 * x];
  }
}
}  // namespace

void yuyvToGray8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, std::uint8_t* dst,
                 std::ptrdiff_t dst_stride) {
  lumaOf422(src, src_stride, width, height, 0, dst, dst_stride);
}

void uyvyToGray8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, std::uint8_t* dst,
                 std::ptrdiff_t dst_stride) {
  lumaOf422(src, src_stride, width, height, 1, dst, dst_stride);
}

}  // namespace flyvo::hal
