#include "flyvo/hal/camera.h"

namespace flyvo::hal {

const char* pixelFormatName(PixelFormat format) {
  switch (format) {
    case PixelFormat::kGray8: return "gray8";
    case PixelFormat::kGray16: return "gray16";
    case PixelFormat::kYuyv: return "yuyv";
    case PixelFormat::kUyvy: return "uyvy";
  }
  return "unknown";
}

}  // namespace flyvo::hal
