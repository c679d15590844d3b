#pragma once
// Helpers for the reloc tests that read real images and the shipped vocabulary.

#include <cstdlib>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "data.h"
#include "flyvo/core/image.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc::testing {

using testsupport::dataDir;

// The vocabulary shipped in data/vocab (FLYVO_VOCAB_FILE), loaded once; empty if it fails
// to load (the failure is reported to the running test).
inline const Vocabulary& shippedVocabulary() {
  static const Vocabulary* voc = [] {
    auto v = Vocabulary::load(FLYVO_VOCAB_FILE);
    EXPECT_TRUE(v) << v.status().toString();
    return v ? new Vocabulary(std::move(*v)) : new Vocabulary();
  }();
  return *voc;
}

inline ImageView8 viewOf(const cv::Mat& m) {
  return {m.ptr<std::uint8_t>(), m.cols, m.rows, static_cast<std::ptrdiff_t>(m.step[0])};
}

}  // namespace flyvo::reloc::testing
