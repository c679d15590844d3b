#include "flyvo/vision/fast.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "flyvo/vision/interpolate.h"
#include "flyvo/vision/kernels.h"

namespace flyvo::vision {
namespace {

// Margin (level pixels) kept free of corners: the score window needs 5, and the patches the
// tracker later cuts around a feature need a little more.
constexpr int kBorder = 8;

}  // namespace

bool isFast9Corner(const ImageView8& img, int x, int y, int threshold) {
  const std::uint8_t* c = img.data + y * img.stride + x;
  // The vector test reads one pixel beyond the circle on the right.
  return x + 4 < img.width ? fast9SegmentTest(c, img.stride, threshold)
                           : scalar::fast9SegmentTest(c, img.stride, threshold);
}

float shiTomasiScore(const ImageView8& img, int x, int y) {
  // The gradients are halves of integer differences: their products and sums are exact in
  // float too, so the integer sums give the same score as summing 0.5 * d in float.
  const GradientSums8 g = gradientSums8x8(img.data + (y - 4) * img.stride + (x - 4), img.stride);
  const float inv_n = 1.0f / 64.0f;
  const float a = 0.25f * static_cast<float>(g.xx) * inv_n;
  const float b = 0.25f * static_cast<float>(g.xy) * inv_n;
  const float c = 0.25f * static_cast<float>(g.yy) * inv_n;
  return 0.5f * (a + c - std::sqrt((a - c) * (a - c) + 4.0f * b * b));
}

Status FastGridDetector::configure(const FastGridConfig& config) {
  if (config.width < 2 * kBorder + 1 || config.height < 2 * kBorder + 1) {
    return {Errc::kInvalid, "FastGridConfig: image " + std::to_string(config.width) + "x" +
                                std::to_string(config.height) + " is too small"};
  }
  if (config.cell_px < 4) {
    return {Errc::kInvalid, "FastGridConfig.cell_px = " + std::to_string(config.cell_px) + ", must be >= 4"};
  }
  if (config.max_corners < 1) {
    return {Errc::kInvalid, "FastGridConfig.max_corners = " + std::to_string(config.max_corners) + ", must be >= 1"};
  }
  if (config.threshold < 1 || config.threshold > 254) {
    return {Errc::kInvalid, "FastGridConfig.threshold = " + std::to_string(config.threshold) + ", must be in [1, 254]"};
  }
  if (config.levels < 1 || config.levels > ImagePyramid::kMaxLevels) {
    return {Errc::kInvalid, "FastGridConfig.levels = " + std::to_string(config.levels) + " out of range"};
  }
  config_ = config;
  cols_ = (config.width + config.cell_px - 1) / config.cell_px;
  rows_ = (config.height + config.cell_px - 1) / config.cell_px;
  const auto n = static_cast<std::size_t>(cols_) * static_cast<std::size_t>(rows_);
  best_.assign(n, Corner{});
  occupied_.assign(n, 0);
  candidates_.assign(static_cast<std::size_t>(config.width), 0);
  return Status::ok();
}

int FastGridDetector::cellOf(float u, float v) const {
  const int cx = std::clamp(static_cast<int>(u) / config_.cell_px, 0, cols_ - 1);
  const int cy = std::clamp(static_cast<int>(v) / config_.cell_px, 0, rows_ - 1);
  return cy * cols_ + cx;
}

void FastGridDetector::resetOccupancy() { std::fill(occupied_.begin(), occupied_.end(), 0); }

void FastGridDetector::setOccupied(float u, float v) {
  if (u < 0.0f || v < 0.0f) return;
  occupied_[static_cast<std::size_t>(cellOf(u, v))] = 1;
}

int FastGridDetector::detect(const ImagePyramid& pyramid, std::span<Corner> out) {
  std::fill(best_.begin(), best_.end(), Corner{});
  const int n_levels = std::min(config_.levels, pyramid.levels());
  for (int level = 0; level < n_levels; ++level) {
    const ImageView8 img = pyramid.level(level);
    const int chunk = static_cast<int>(candidates_.size());
    for (int y = kBorder; y < img.height - kBorder; ++y) {
      // The vector pretest rejects most pixels; the full segment test and the score run on
      // the few left, in the same order as a plain scan, so the corners are the same.
      for (int x_begin = kBorder; x_begin < img.width - kBorder; x_begin += chunk) {
        const int n_cand = fastPretest(img.row(y) + x_begin, img.stride, std::min(chunk, img.width - kBorder - x_begin),
                                       config_.threshold, candidates_.data());
        for (int k = 0; k < n_cand; ++k) {
          const int x = x_begin + candidates_[static_cast<std::size_t>(k)];
          const float u0 = baseFromLevel(static_cast<float>(x), level);
          const float v0 = baseFromLevel(static_cast<float>(y), level);
          const auto cell = static_cast<std::size_t>(cellOf(u0, v0));
          if (occupied_[cell] || !isFast9Corner(img, x, y, config_.threshold)) continue;
          const float score = shiTomasiScore(img, x, y);
          if (score > best_[cell].score) best_[cell] = Corner{u0, v0, score, level};
        }
      }
    }
  }
  // Compact the filled cells in place (cell order keeps the result deterministic), then
  // move the strongest to the front.
  std::size_t n = 0;
  for (const Corner& c : best_) {
    if (c.score >= config_.min_score && c.score > 0.0f) best_[n++] = c;
  }
  const std::size_t keep = std::min({n, out.size(), static_cast<std::size_t>(config_.max_corners)});
  std::partial_sort(best_.begin(), best_.begin() + static_cast<std::ptrdiff_t>(keep),
                    best_.begin() + static_cast<std::ptrdiff_t>(n),
                    [](const Corner& a, const Corner& b) { return a.score > b.score; });
  std::copy(best_.begin(), best_.begin() + static_cast<std::ptrdiff_t>(keep), out.begin());
  return static_cast<int>(keep);
}

}  // namespace flyvo::vision
