#include "flyvo/frontend/reprojector.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "flyvo/vision/camera_f.h"
#include "flyvo/vision/interpolate.h"
#include "flyvo/vision/patch.h"

namespace flyvo::frontend {

Status Reprojector::configure(const ReprojectorConfig& config, const CameraModel& cam, int max_points) {
  if (config.cell_px < 8) {
    return {Errc::kInvalid, "ReprojectorConfig.cell_px = " + std::to_string(config.cell_px) + ", must be >= 8"};
  }
  if (config.max_features < 1 || config.max_candidates_per_cell < 1) {
    return {Errc::kInvalid, "ReprojectorConfig: max_features and max_candidates_per_cell must be >= 1"};
  }
  if (cam.width <= 2 * config.border_px || cam.height <= 2 * config.border_px) {
    return {Errc::kInvalid, "Reprojector: image smaller than twice border_px"};
  }
  config_ = config;
  cam_ = cam;
  cam_f_ = vision::CameraF::fromModel(cam);
  pinhole_field_only_ = false;
  cols_ = (cam.width + config.cell_px - 1) / config.cell_px;
  rows_ = (cam.height + config.cell_px - 1) / config.cell_px;
  const auto n = static_cast<std::size_t>(max_points);
  candidates_.resize(n);
  sorted_.resize(n);
  cell_of_candidate_.resize(n);
  const int n_cells = cols_ * rows_;
  cell_start_.assign(static_cast<std::size_t>(n_cells) + 1, 0);
  cell_order_.resize(static_cast<std::size_t>(n_cells));
  for (int i = 0; i < n_cells; ++i) cell_order_[static_cast<std::size_t>(i)] = i;
  // A fixed Fisher-Yates shuffle with a small LCG: the same order on every run and platform.
  std::uint32_t state = 12345u;
  for (int i = n_cells - 1; i > 0; --i) {
    state = state * 1664525u + 1013904223u;
    const int j = static_cast<int>((state >> 8) % static_cast<std::uint32_t>(i + 1));
    std::swap(cell_order_[static_cast<std::size_t>(i)], cell_order_[static_cast<std::size_t>(j)]);
  }
  return Status::ok();
}

bool Reprojector::matchPoint(const map::Map& map, const map::MapPoint& point, const vision::ImagePyramid& cur,
                             const SE3& T_c_w, Eigen::Vector2f* px_cur, int* level, ReprojectStats* stats) {
  ReprojectStats dummy;
  ReprojectStats& st = stats ? *stats : dummy;
  ++st.fail_warp;  // until the patch is warped
  if (point.n_obs == 0) return false;
  // The observation whose viewing ray is closest to the current one warps the least.
  const Eigen::Vector3d c_cur = T_c_w.inverse().translation();
  const Eigen::Vector3d dir_cur = (point.p_w - c_cur).normalized();
  int best = -1;
  double best_cos = -2.0;
  for (int i = 0; i < point.n_obs; ++i) {
    const map::Observation& o = point.obs[static_cast<std::size_t>(i)];
    if (!map.isKeyframe(o.keyframe)) continue;
    const double cosang = (point.p_w - map.keyframe(o.keyframe).center()).normalized().dot(dir_cur);
    if (cosang > best_cos) {
      best_cos = cosang;
      best = i;
    }
  }
  if (best < 0) return false;
  const map::Observation& obs = point.obs[static_cast<std::size_t>(best)];
  const map::Keyframe& kf = map.keyframe(obs.keyframe);
  const SE3 T_ref_w = kf.T_w_c.inverse();
  const double depth_ref = (T_ref_w * point.p_w).z();
  if (depth_ref <= 1e-6) return false;
  const SE3 T_cur_ref = T_c_w * kf.T_w_c;
  const int ref_level = obs.level;
  constexpr int kPatch = 8;
  const double half_px = static_cast<double>((kPatch / 2 + 1) << ref_level);
  Eigen::Matrix2d A_cur_ref;
  if (cam_.distortion == DistortionModel::kNone) {
    if (!vision::affineWarpPinhole(cam_, obs.px.cast<double>(), depth_ref, T_cur_ref, half_px, &A_cur_ref))
      return false;
  } else {
    Eigen::Matrix2f A_f;
    if (!vision::affineWarpCamera(cam_f_, (T_ref_w * point.p_w).cast<float>(), T_cur_ref.rotationMatrix().cast<float>(),
                                  T_cur_ref.translation().cast<float>(), &A_f)) {
      return false;
    }
    A_cur_ref = A_f.cast<double>();
  }
  if (std::abs(A_cur_ref.determinant()) < 1e-3) return false;
  // A feature found at a coarse level has no fine texture to align on: an up-sampled coarse
  // reference against the sharp fine image neither converges nor agrees, so align it at
  // least at its own level.
  const int search_level =
      std::min(std::max(vision::bestSearchLevel(A_cur_ref, cur.levels() - 1), ref_level), cur.levels() - 1);
  const float scale = static_cast<float>(1 << search_level) / static_cast<float>(1 << ref_level);
  const Eigen::Matrix2f A_src_dst = A_cur_ref.inverse().cast<float>() * scale;
  const Eigen::Vector2f px_ref_l(vision::levelFromBase(obs.px.x(), ref_level),
                                 vision::levelFromBase(obs.px.y(), ref_level));
  float patch[(kPatch + 2) * (kPatch + 2)];
  if (!vision::warpAffinePatch(kf.pyramid.level(ref_level), A_src_dst, px_ref_l, kPatch + 2, patch)) return false;
  --st.fail_warp;
  Eigen::Vector2f px_l(vision::levelFromBase(px_cur->x(), search_level),
                       vision::levelFromBase(px_cur->y(), search_level));
  const vision::Align2DResult r = vision::align2D(cur.level(search_level), patch, kPatch, config_.align, &px_l);
  st.align_iterations += r.iterations;
  if (!r.converged) {
    ++st.fail_converge;
    return false;
  }
  // A gain far from 1 means the patch was fitted to something flat or different, not moved.
  if (r.rms > config_.max_align_rms || r.gain < config_.min_gain || r.gain > config_.max_gain) {
    ++st.fail_photo;
    return false;
  }
  *px_cur =
      Eigen::Vector2f(vision::baseFromLevel(px_l.x(), search_level), vision::baseFromLevel(px_l.y(), search_level));
  *level = search_level;
  return true;
}

ReprojectStats Reprojector::reproject(map::Map& map, const vision::ImagePyramid& cur, const SE3& T_c_w,
                                      std::uint64_t frame_id, std::span<FeatureMatch> out) {
  ReprojectStats stats;
  const auto border = static_cast<double>(config_.border_px);
  std::size_t n = 0;
  // Pinhole keeps its closed form (the results of the resampled path, bit for bit).
  const bool pinhole = cam_.distortion == DistortionModel::kNone;
  for (int k = 0; k < map.maxKeyframes(); ++k) {
    const map::KeyframeSlot slot(k);
    if (!map.isKeyframe(slot)) continue;
    for (const map::PointId pid : map.keyframe(slot).points) {
      map::MapPoint& p = map.point(pid);
      if (p.last_projected_frame == frame_id) continue;
      p.last_projected_frame = frame_id;
      const Eigen::Vector3d p_c = T_c_w * p.p_w;
      if (p_c.z() <= 1e-6) continue;
      // The field test first: it is a fraction of a lens projection and refuses most points.
      if (pinhole_field_only_ && !vision::inPinholeField(cam_, p_c, border)) continue;
      Eigen::Vector2d uv;
      if (pinhole) {
        uv = Eigen::Vector2d(cam_.fx * p_c.x() / p_c.z() + cam_.cx, cam_.fy * p_c.y() / p_c.z() + cam_.cy);
      } else {
        // The lens in float: the candidate pixel is stored in float anyway, and the double
        // projection (not inlined, with its Jacobian) was most of this loop.
        Eigen::Vector2f uv_f;
        if (!cam_f_.project(p_c.cast<float>(), &uv_f)) continue;
        uv = uv_f.cast<double>();
      }
      if (!cam_.isInFrame(uv, border) || n == candidates_.size()) continue;
      candidates_[n] = Candidate{pid, uv.cast<float>()};
      cell_of_candidate_[n] =
          static_cast<int>(uv.y()) / config_.cell_px * cols_ + static_cast<int>(uv.x()) / config_.cell_px;
      ++n;
    }
  }
  stats.candidates = static_cast<int>(n);
  // Counting sort by cell, stable, so the result depends only on the map's contents.
  std::fill(cell_start_.begin(), cell_start_.end(), 0);
  for (std::size_t i = 0; i < n; ++i) ++cell_start_[static_cast<std::size_t>(cell_of_candidate_[i]) + 1];
  for (std::size_t c = 1; c < cell_start_.size(); ++c) cell_start_[c] += cell_start_[c - 1];
  for (std::size_t i = 0; i < n; ++i) {
    sorted_[static_cast<std::size_t>(cell_start_[static_cast<std::size_t>(cell_of_candidate_[i])]++)] = candidates_[i];
  }
  // cell_start_[c] now holds the end of cell c; the start is the end of cell c - 1.
  const std::size_t cap = std::min(out.size(), static_cast<std::size_t>(config_.max_features));
  std::size_t m = 0;
  for (const int cell : cell_order_) {
    if (m == cap) break;
    const int begin = cell == 0 ? 0 : cell_start_[static_cast<std::size_t>(cell - 1)];
    const int end = cell_start_[static_cast<std::size_t>(cell)];
    if (begin == end) continue;
    // Points with the best record go first.
    std::sort(sorted_.begin() + begin, sorted_.begin() + end, [&](const Candidate& a, const Candidate& b) {
      const map::MapPoint& pa = map.point(a.point);
      const map::MapPoint& pb = map.point(b.point);
      if (pa.n_matches != pb.n_matches) return pa.n_matches > pb.n_matches;
      return a.point < b.point;
    });
    const int tries = std::min(end - begin, config_.max_candidates_per_cell);
    for (int j = 0; j < tries; ++j) {
      const Candidate& c = sorted_[static_cast<std::size_t>(begin + j)];
      map::MapPoint& p = map.point(c.point);
      Eigen::Vector2f px = c.px;
      int level = 0;
      ++stats.attempts;
      if (matchPoint(map, p, cur, T_c_w, &px, &level, &stats)) {
        ++p.n_matches;
        out[m++] = FeatureMatch{c.point, px, level};
        break;
      }
      ++p.n_failed_matches;
      if (p.n_failed_matches > config_.max_failures && p.n_failed_matches > 3 * p.n_matches) {
        map.removePoint(c.point);
        ++stats.removed_points;
      }
    }
  }
  stats.matches = static_cast<int>(m);
  return stats;
}

}  // namespace flyvo::frontend
