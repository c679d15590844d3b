#pragma once
// Pixel conversions shared by the live backends. Each writes into a caller-owned buffer and
// allocates nothing, so a backend may run them per frame after start(). Strides are in units
// of the element type of the pointer they describe.

#include <cstddef>
#include <cstdint>

namespace flyvo::hal {

// Copies 8-bit grey rows (source rows may be padded).
void copyGray8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, std::uint8_t* dst,
               std::ptrdiff_t dst_stride);

// Reduces LSB-aligned 16-bit grey with `bits` significant bits (8..16) to 8 bit by dropping
// the low bits. Stray high bits saturate to 255 rather than wrapping.
void gray16ToGray8(const std::uint16_t* src, std::ptrdiff_t src_stride, int width, int height, int bits,
                   std::uint8_t* dst, std::ptrdiff_t dst_stride);

// Luma of packed 4:2:2: YUYV has Y at even bytes, UYVY at odd bytes. src_stride is in bytes.
void yuyvToGray8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, std::uint8_t* dst,
                 std::ptrdiff_t dst_stride);
void uyvyToGray8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, std::uint8_t* dst,
                 std::ptrdiff_t dst_stride);

}  // namespace flyvo::hal
