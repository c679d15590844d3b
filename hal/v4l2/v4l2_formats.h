#pragma once
// The pixel formats the V4L2 backend can convert, and the names its messages use.

#include <cstdint>
#include <string>

#include <linux/videodev2.h>

#include "flyvo/hal/camera.h"

namespace flyvo::hal {

struct V4l2FormatTraits {
  std::uint32_t fourcc;
  PixelFormat format;
  int bits;             // significant bits per sample
  int bytes_per_pixel;  // in the packed line
};

// In order of preference for a requested PixelFormat.
inline constexpr V4l2FormatTraits kV4l2Formats[] = {
    {V4L2_PIX_FMT_GREY, PixelFormat::kGray8, 8, 1},  {V4L2_PIX_FMT_Y16, PixelFormat::kGray16, 16, 2},
    {V4L2_PIX_FMT_Y12, PixelFormat::kGray16, 12, 2}, {V4L2_PIX_FMT_Y10, PixelFormat::kGray16, 10, 2},
    {V4L2_PIX_FMT_YUYV, PixelFormat::kYuyv, 8, 2},   {V4L2_PIX_FMT_UYVY, PixelFormat::kUyvy, 8, 2},
};

// nullptr for a fourcc flyvo cannot convert.
const V4l2FormatTraits* v4l2FormatTraits(std::uint32_t fourcc);
// "GREY", "YUYV", ...; unprintable bytes as '?'.
std::string fourccText(std::uint32_t fourcc);
// "ENODEV", ...
const char* errnoName(int err);

}  // namespace flyvo::hal
