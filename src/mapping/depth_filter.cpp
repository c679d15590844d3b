#include "flyvo/mapping/depth_filter.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "flyvo/mapping/depth_filter_params.h"

namespace flyvo::mapping {

namespace {
bool isFinite(double v) { return std::isfinite(v); }
}  // namespace

Status DepthFilterConfig::validate() const { return config::check(*this, "DepthFilterConfig."); }

Result<DepthFilter> DepthFilter::create(const DepthFilterConfig& config, const CameraModel& camera) {
  if (Status s = config.validate(); !s) return s;
  if (Status s = camera.validate(); !s) {
    return Status(s.code(), "depth filter camera: " + s.message());
  }
  return DepthFilter(config, camera);
}

std::size_t DepthFilter::bytes(const DepthFilterConfig& config) {
  return static_cast<std::size_t>(config.capacity) * (sizeof(Seed) + sizeof(SearchTemplate) + 2 * sizeof(std::int32_t));
}

DepthFilter::DepthFilter(const DepthFilterConfig& config, const CameraModel& camera)
    : config_(config),
      camera_(camera),
      search_(config, camera),
      px_error_angle_(pixelErrorAngle(camera, config.pixel_noise)) {
  const auto n = static_cast<std::size_t>(config_.capacity);
  slots_.resize(n);
  templates_.resize(n);
  order_.reserve(n);
  free_.reserve(n);
  // Highest slot on top, so slots fill in index order (only matters for cache locality).
  for (std::size_t i = n; i-- > 0;) free_.push_back(static_cast<std::int32_t>(i));
}

bool DepthFilter::isConverged(const SeedState& s) const {
  return std::sqrt(s.sigma2) < s.z_range / config_.convergence_ratio &&
         s.inlierRatio() > config_.min_converged_inlier_ratio;
}

void DepthFilter::dropOldest(int count) {
  count = std::min(count, static_cast<int>(order_.size()));
  for (int i = 0; i < count; ++i) free_.push_back(order_[static_cast<std::size_t>(i)]);
  std::copy(order_.begin() + count, order_.end(), order_.begin());
  order_.resize(order_.size() - static_cast<std::size_t>(count));
  stats_.dropped_full += static_cast<std::uint64_t>(count);
}

Result<int> DepthFilter::addKeyframe(FrameId keyframe_id, const SE3& T_w_kf, std::span<const ImageView8> pyramid,
                                     std::span<const SeedPixel> pixels, double depth_mean, double depth_min) {
  if (pyramid.empty() || pyramid[0].empty()) {
    return Status(Errc::kInvalid, "depth filter addKeyframe(" + std::to_string(keyframe_id.value) + "): empty pyramid");
  }
  if (!(depth_mean > 0.0) || !(depth_min > 0.0) || !isFinite(depth_mean) || !isFinite(depth_min)) {
    return Status(Errc::kInvalid, "depth filter addKeyframe(" + std::to_string(keyframe_id.value) +
                                      "): depth_mean and depth_min must be finite and > 0, got " +
                                      std::to_string(depth_mean) + ", " + std::to_string(depth_min));
  }
  std::size_t n = pixels.size();
  if (n > static_cast<std::size_t>(config_.capacity)) {
    stats_.dropped_full += n - static_cast<std::size_t>(config_.capacity);
    n = static_cast<std::size_t>(config_.capacity);
  }
  const int room = static_cast<int>(free_.size());
  if (static_cast<int>(n) > room) dropOldest(static_cast<int>(n) - room);
  int added = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t slot = free_.back();
    Seed& seed = slots_[static_cast<std::size_t>(slot)];
    if (!makeSeed(camera_, keyframe_id, T_w_kf, pyramid, pixels[i], depth_mean, depth_min, &seed)) {
      ++stats_.rejected_pixels;
      continue;
    }
    free_.pop_back();
    templates_[static_cast<std::size_t>(slot)].level = -1;
    seed.id = next_seed_id_++;
    order_.push_back(slot);
    ++added;
  }
  stats_.seeds_added += static_cast<std::uint64_t>(added);
  return added;
}

Result<UpdateSummary> DepthFilter::update(std::span<const ImageView8> pyramid, const SE3& T_w_cur,
                                          std::span<ConvergedPoint> converged) {
  if (pyramid.empty() || pyramid[0].empty()) return Status(Errc::kInvalid, "depth filter update: empty pyramid");
  UpdateSummary summary;
  std::size_t write = 0;
  for (std::size_t read = 0; read < order_.size(); ++read) {
    const std::int32_t slot = order_[read];
    Seed& seed = slots_[static_cast<std::size_t>(slot)];
    EpipolarMatch match;
    const SearchResult r = search_.find(seed, pyramid, T_w_cur, &match, &templates_[static_cast<std::size_t>(slot)]);
    if (match.template_reused) ++stats_.templates_reused;
    switch (r) {
      case SearchResult::kFound: {
        const SE3 T_ref_cur = seed.T_w_ref.inverse() * T_w_cur;
        const double tau = computeTau(T_ref_cur, seed.f_ref, match.depth, px_error_angle_);
        const double tau2 = inverseDepthVariance(match.depth, tau);
        seed.state = updateSeed(seed.state, 1.0 / match.depth, tau2);
        ++seed.n_updates;
        ++stats_.measurements;
        ++summary.measured;
        break;
      }
      case SearchResult::kNoMatch:
      case SearchResult::kRefineFailed:
      case SearchResult::kTriangulationFailed:
        // Visible but not found where the model expects it: evidence of an outlier (SVO).
        seed.state.b += 1.0;
        ++stats_.search_failures;
        ++summary.failed;
        break;
      case SearchResult::kLowBaseline: ++stats_.skipped_low_baseline; break;
      case SearchResult::kNotVisible:
      case SearchResult::kTooLong:
      case SearchResult::kWarpFailed: ++stats_.skipped_not_visible; break;
    }

    const SeedState& st = seed.state;
    bool remove = false;
    if (!isFinite(st.mu) || !(st.mu > 0.0) || !isFinite(st.sigma2) || !(st.sigma2 > 0.0)) {
      ++stats_.removed_diverged;
      ++summary.removed;
      remove = true;
    } else if (st.inlierRatio() < config_.min_inlier_ratio) {
      ++stats_.removed_outlier;
      ++summary.removed;
      remove = true;
    } else if (isConverged(st)) {
      if (static_cast<std::size_t>(summary.converged_written) < converged.size()) {
        ConvergedPoint& out = converged[static_cast<std::size_t>(summary.converged_written++)];
        out.depth_ref = 1.0 / st.mu;
        out.p_w = seed.T_w_ref * (seed.f_ref * out.depth_ref);
        out.ref_keyframe_id = seed.ref_keyframe_id;
        out.px_ref = seed.px_ref;
        out.f_ref = seed.f_ref;
        out.level = seed.level;
        out.sigma_inv_depth = std::sqrt(st.sigma2);
        out.seed_id = seed.id;
        ++stats_.converged;
        remove = true;
      } else {
        ++stats_.handout_deferred;
      }
    }
    if (remove) {
      free_.push_back(slot);
    } else {
      order_[write++] = slot;
    }
  }
  order_.resize(write);
  return summary;
}

template <typename Pred>
int DepthFilter::removeSeedsIf(Pred&& drop) {
  std::size_t write = 0;
  int removed = 0;
  for (std::size_t read = 0; read < order_.size(); ++read) {
    const std::int32_t slot = order_[read];
    if (drop(slots_[static_cast<std::size_t>(slot)])) {
      free_.push_back(slot);
      ++removed;
    } else {
      order_[write++] = slot;
    }
  }
  order_.resize(write);
  stats_.removed_keyframe += static_cast<std::uint64_t>(removed);
  return removed;
}

int DepthFilter::removeKeyframe(FrameId keyframe_id) {
  return removeSeedsIf([&](const Seed& seed) { return seed.ref_keyframe_id == keyframe_id; });
}

int DepthFilter::retainKeyframes(std::span<const FrameId> keyframe_ids) {
  return removeSeedsIf([&](const Seed& seed) {
    return std::find(keyframe_ids.begin(), keyframe_ids.end(), seed.ref_keyframe_id) == keyframe_ids.end();
  });
}

int DepthFilter::setKeyframePose(FrameId keyframe_id, const SE3& T_w_kf) {
  int moved = 0;
  for (const std::int32_t slot : order_) {
    Seed& seed = slots_[static_cast<std::size_t>(slot)];
    if (seed.ref_keyframe_id == keyframe_id) {
      seed.T_w_ref = T_w_kf;
      ++moved;
    }
  }
  return moved;
}

}  // namespace flyvo::mapping
