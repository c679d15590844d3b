#include "flyvo/reloc/orb.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "orb_impl.h"

namespace flyvo::reloc {

Status OrbExtractorConfig::validate() const {
  if (max_features < 1 || max_features > 100000)
    return {Errc::kInvalid, "orb.max_features = " + std::to_string(max_features) + ": must be 1..100000"};
  if (levels < 1 || levels > 16) return {Errc::kInvalid, "orb.levels = " + std::to_string(levels) + ": must be 1..16"};
  if (!(scale_factor > 1.0f) || scale_factor > 2.0f)
    return {Errc::kInvalid, "orb.scale_factor = " + std::to_string(scale_factor) + ": must be in (1, 2]"};
  if (fast_threshold < 1 || fast_threshold > 255)
    return {Errc::kInvalid, "orb.fast_threshold = " + std::to_string(fast_threshold) + ": must be 1..255"};
  if (extra_min_level < 0 || extra_min_level >= levels)
    return {Errc::kInvalid, "orb.extra_min_level = " + std::to_string(extra_min_level) + ": must be 0..levels - 1"};
  if (!(min_distance_px >= 0.0f) || min_distance_px > 64.0f)
    return {Errc::kInvalid, "orb.min_distance_px must be in [0, 64]"};
  if (width <= 2 * kEdgeThreshold || height <= 2 * kEdgeThreshold || width > 16384 || height > 16384)
    return {Errc::kInvalid, "orb image size " + std::to_string(width) + "x" + std::to_string(height) +
                                ": must exceed " + std::to_string(2 * kEdgeThreshold) +
                                " px each way (and be at most 16384)"};
  return Status::ok();
}

OrbExtractor::OrbExtractor(const OrbExtractorConfig& config) : config_(config), impl_(std::make_unique<Impl>()) {}
OrbExtractor::~OrbExtractor() = default;

Result<std::unique_ptr<OrbExtractor>> OrbExtractor::create(const OrbExtractorConfig& config) {
  if (Status s = config.validate(); !s) return s;
  std::unique_ptr<OrbExtractor> e(new OrbExtractor(config));
  Impl& im = *e->impl_;
  im.initLevels(config);
  im.initDescriptorTables(config);
  const auto level0 = static_cast<std::size_t>(config.width) * static_cast<std::size_t>(config.height);
  im.smooth_a.assign(level0, 0);
  im.smooth_b.assign(level0, 0);
  im.smooth_row.assign(static_cast<std::size_t>(config.width), 0);
  im.blend.assign(static_cast<std::size_t>(config.width), 0);
  im.pretest.assign(static_cast<std::size_t>(config.width), 0);
  for (int r = 0; r < 3; ++r) {
    im.ring_score[static_cast<std::size_t>(r)].assign(static_cast<std::size_t>(config.width), 0);
    im.ring_xs[static_cast<std::size_t>(r)].assign(static_cast<std::size_t>(config.width), 0);
  }
  int max_budget = 0;
  for (const Impl::Level& lv : im.levels) max_budget = std::max(max_budget, lv.budget);
  im.level_dets.reserve(static_cast<std::size_t>(4 * max_budget + 64));
  im.detected.reserve(static_cast<std::size_t>(config.max_features));
  im.feature_px.reserve(static_cast<std::size_t>(config.max_features));
  im.grid_cell = std::max(1, static_cast<int>(std::ceil(config.min_distance_px)));
  im.grid_cols = config.width / im.grid_cell + 1;
  im.grid_rows = config.height / im.grid_cell + 1;
  im.grid_head.assign(static_cast<std::size_t>(im.grid_cols) * static_cast<std::size_t>(im.grid_rows), -1);
  im.grid_next.assign(static_cast<std::size_t>(config.max_features), -1);
  return e;
}

Status OrbExtractor::extract(ImageView8 image, std::span<const Corner> given, OrbFeatures* out) {
  if (out == nullptr) return {Errc::kInvalid, "OrbExtractor::extract: out is null"};
  if (image.empty()) return {Errc::kInvalid, "OrbExtractor::extract: empty image"};
  if (image.width != config_.width || image.height != config_.height)
    return {Errc::kInvalid, "OrbExtractor::extract: image is " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + ", configured for " + std::to_string(config_.width) +
                                "x" + std::to_string(config_.height)};
  const int cap = config_.max_features;
  if (static_cast<int>(out->features.capacity()) < cap || static_cast<int>(out->descriptors.capacity()) < cap)
    return {Errc::kFull, "OrbExtractor::extract: output capacity below max_features = " + std::to_string(cap)};

  Impl& im = *impl_;
  out->features.clear();
  out->descriptors.clear();
  im.feature_px.clear();
  const int border = kEdgeThreshold + 1;
  for (std::size_t i = 0; i < given.size() && out->size() < cap; ++i) {
    const auto x = static_cast<int>(std::lround(given[i].x));
    const auto y = static_cast<int>(std::lround(given[i].y));
    if (x < border || y < border || x >= image.width - border || y >= image.height - border) continue;
    OrbFeature f;
    f.x = given[i].x;
    f.y = given[i].y;
    f.given_index = static_cast<std::int32_t>(i);
    out->features.push_back(f);
    im.feature_px.push_back({static_cast<std::int16_t>(x), static_cast<std::int16_t>(y)});
  }
  const int n_given = out->size();
  int top_used = 0;
  if (n_given < cap) {
    top_used = im.top_level;
    im.addDetections(image, config_, n_given, out);
  }
  im.describeAll(image, top_used, out);
  return Status::ok();
}

}  // namespace flyvo::reloc
