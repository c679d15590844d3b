#pragma once
// Helpers for the reloc tests that read real images and the shipped vocabulary.

#include <cstdlib>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flyvo/core/image.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc::testing {

inline std::string dataDir() {
  const char* env = std::getenv("FLYVO_DATA_DIR");
  return env != nullptr && env[0] != '\0' ? std::string(env) : std::string(FLYVO_DEFAULT_DATA_DIR);
}

inline ImageView8 viewOf(const cv::Mat& m) {
  return {m.ptr<std::uint8_t>(), m.cols, m.rows, static_cast<std::ptrdiff_t>(m.step[0])};
}

}  // namespace flyvo::reloc::testing
