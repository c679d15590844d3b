#include "guided_matcher.h"

#include <algorithm>
#include <limits>

namespace flyvo::reloc {

GuidedMatcher::GuidedMatcher(const RelocaliserConfig& config, const CameraModel& camera)
    : config_(config), camera_(camera) {
  const auto qn = static_cast<std::size_t>(config.query_features);
  grid_cols_ = (camera.width + kGridCellPx - 1) / kGridCellPx;
  grid_rows_ = (camera.height + kGridCellPx - 1) / kGridCellPx;
  grid_start_.resize(static_cast<std::size_t>(grid_cols_ * grid_rows_ + 1));
  grid_items_.resize(qn);
  near_.reserve(static_cast<std::size_t>(config.max_keyframes));
  dist_.resize(qn);
  p_w_.resize(qn);
  entry_.resize(qn);
}

void GuidedMatcher::buildGrid(const QueryFrame& query) {
  const int nq = query.size();
  std::fill(grid_start_.begin(), grid_start_.end(), 0);
  const auto cellOf = [this](const Eigen::Vector2d& uv) {
    const int cx = std::clamp(static_cast<int>(uv.x()) / kGridCellPx, 0, grid_cols_ - 1);
    const int cy = std::clamp(static_cast<int>(uv.y()) / kGridCellPx, 0, grid_rows_ - 1);
    return static_cast<std::size_t>(cy * grid_cols_ + cx);
  };
  for (int i = 0; i < nq; ++i) ++grid_start_[cellOf(query.uv[static_cast<std::size_t>(i)]) + 1];
  for (std::size_t c = 1; c < grid_start_.size(); ++c) grid_start_[c] += grid_start_[c - 1];
  // Fill back to front, so each cell's range ends where the next one starts.
  for (int i = nq - 1; i >= 0; --i) {
    const std::size_t c = cellOf(query.uv[static_cast<std::size_t>(i)]);
    grid_items_[static_cast<std::size_t>(--grid_start_[c + 1])] = i;
  }
  // grid_start_[c + 1] now holds the start of cell c; shift so cell c spans [start[c], start[c+1]).
  for (std::size_t c = 0; c + 1 < grid_start_.size(); ++c) grid_start_[c] = grid_start_[c + 1];
  grid_start_.back() = nq;
}

int GuidedMatcher::match(const SE3& T_c_w, int candidate_slot, const QueryFrame& query, const KeyframeStore& store,
                         Correspondences* out) {
  const Eigen::Vector3d center = T_c_w.inverse().translation();
  near_.clear();
  for (int i = 0; i < store.slotCount(); ++i) {
    if (store.slot(i).id < 0 || i == candidate_slot) continue;
    near_.emplace_back((store.slot(i).T_w_c.translation() - center).squaredNorm(), i);
  }
  const std::size_t n_near = std::min(near_.size(), static_cast<std::size_t>(config_.guided_keyframes - 1));
  std::partial_sort(near_.begin(), near_.begin() + static_cast<std::ptrdiff_t>(n_near), near_.end());
  near_.resize(n_near);
  near_.emplace_back(0.0, candidate_slot);

  const int nq = query.size();
  std::fill_n(dist_.begin(), nq, std::numeric_limits<int>::max());
  const double r = config_.guided_radius_px;
  const double r2 = r * r;
  for (const auto& [d2, s] : near_) {
    const std::size_t base = store.firstEntry(s);
    const int np = store.slot(s).points;
    for (int j = 0; j < np; ++j) {
      const Eigen::Vector3d& p_w = store.point(base + static_cast<std::size_t>(j));
      Eigen::Vector2d uv;
      if (!camera_.project(T_c_w * p_w, &uv)) continue;
      const int x0 = std::max(0, static_cast<int>((uv.x() - r) / kGridCellPx));
      const int x1 = std::min(grid_cols_ - 1, static_cast<int>((uv.x() + r) / kGridCellPx));
      const int y0 = std::max(0, static_cast<int>((uv.y() - r) / kGridCellPx));
      const int y1 = std::min(grid_rows_ - 1, static_cast<int>((uv.y() + r) / kGridCellPx));
      const OrbDescriptor& desc = store.descriptor(base + static_cast<std::size_t>(j));
      Best2 b;
      for (int cy = y0; cy <= y1; ++cy) {
        for (int cx = x0; cx <= x1; ++cx) {
          const auto cell = static_cast<std::size_t>(cy * grid_cols_ + cx);
          for (std::int32_t k = grid_start_[cell]; k < grid_start_[cell + 1]; ++k) {
            const auto q = static_cast<std::size_t>(grid_items_[static_cast<std::size_t>(k)]);
            if (query.norm_ok[q] == 0 || (query.uv[q] - uv).squaredNorm() > r2) continue;
            b.offer(hammingDistance(desc, query.feats.descriptors[q]), static_cast<int>(q));
          }
        }
      }
      if (b.index < 0 || b.best > config_.guided_max_hamming) continue;
      if (b.second != std::numeric_limits<int>::max() &&
          !(static_cast<float>(b.best) < config_.guided_ratio * static_cast<float>(b.second)))
        continue;
      // One map point per query corner: the same point seen from several keyframes lands on
      // the same corner, and only its closest description counts.
      const auto q = static_cast<std::size_t>(b.index);
      if (b.best < dist_[q]) {
        dist_[q] = b.best;
        p_w_[q] = p_w;
        entry_[q] = static_cast<std::int32_t>(base + static_cast<std::size_t>(j));
      }
    }
  }
  int m = 0;
  for (int i = 0; i < nq; ++i) {
    const auto q = static_cast<std::size_t>(i);
    if (dist_[q] == std::numeric_limits<int>::max()) continue;
    const auto k = static_cast<std::size_t>(m++);
    out->object[k] = p_w_[q];
    out->image[k] = query.norm[q];
    out->uv[k] = query.uv[q];
    out->entry[k] = entry_[q];
  }
  return m;
}

}  // namespace flyvo::reloc
