#include "flyvo/map/map.h"

#include <algorithm>
#include <string>

namespace flyvo::map {

Status Map::configure(const MapConfig& config) {
  if (config.max_keyframes < 2) {
    return {Errc::kInvalid, "MapConfig.max_keyframes = " + std::to_string(config.max_keyframes) + ", must be >= 2"};
  }
  if (config.max_points < 1 || config.max_points_per_keyframe < 1) {
    return {Errc::kInvalid, "MapConfig.max_points and max_points_per_keyframe must be >= 1"};
  }
  // Level 0 and the smaller levels (a quarter each) are under 4/3 of the image.
  const std::int64_t pyramid_bytes = std::int64_t{config.width} * config.height * 4 / 3;
  const std::int64_t bytes =
      std::int64_t{config.max_keyframes} *
          (pyramid_bytes + std::int64_t{config.max_points_per_keyframe} * static_cast<std::int64_t>(sizeof(PointId))) +
      std::int64_t{config.max_points} * static_cast<std::int64_t>(sizeof(MapPoint) + sizeof(PointId));
  if (bytes > kMaxMapBytes) {
    return {Errc::kInvalid, "MapConfig: " + std::to_string(config.max_keyframes) + " keyframes of " +
                                std::to_string(config.width) + "x" + std::to_string(config.height) + " with " +
                                std::to_string(config.max_points_per_keyframe) + " points each and " +
                                std::to_string(config.max_points) + " points need " + std::to_string(bytes >> 20) +
                                " MiB, over the map's budget of " + std::to_string(kMaxMapBytes >> 20) +
                                " MiB (lower map.max_keyframes, map.max_points or map.max_points_per_keyframe)"};
  }
  config_ = config;
  keyframes_.clear();
  keyframes_.resize(static_cast<std::size_t>(config.max_keyframes));
  for (Keyframe& kf : keyframes_) {
    if (Status s = kf.pyramid.configure(config.width, config.height, config.pyramid_levels); !s) {
      return {s.code(), "MapConfig: " + s.message()};
    }
    kf.points.reserve(static_cast<std::size_t>(config.max_points_per_keyframe));
  }
  points_.assign(static_cast<std::size_t>(config.max_points), MapPoint{});
  free_points_.reserve(static_cast<std::size_t>(config.max_points));
  clear();
  return Status::ok();
}

std::size_t Map::bytes(const MapConfig& config) {
  const auto kfs = static_cast<std::size_t>(config.max_keyframes);
  const auto points = static_cast<std::size_t>(config.max_points);
  const std::size_t keyframe = sizeof(Keyframe) +
                               vision::ImagePyramid::bytes(config.width, config.height, config.pyramid_levels) +
                               static_cast<std::size_t>(config.max_points_per_keyframe) * sizeof(PointId);
  return kfs * keyframe + points * (sizeof(MapPoint) + sizeof(int));
}

void Map::clear() {
  for (Keyframe& kf : keyframes_) {
    kf.used = false;
    kf.points.clear();
  }
  for (MapPoint& p : points_) p = MapPoint{};
  free_points_.clear();
  // Highest index at the bottom so ids are handed out 0, 1, 2, ... deterministically.
  for (int i = config_.max_points - 1; i >= 0; --i) free_points_.push_back(i);
  n_keyframes_ = 0;
}

KeyframeSlot Map::nearestKeyframe(const Eigen::Vector3d& center) const {
  KeyframeSlot best;
  double best_d = 0.0;
  for (int i = 0; i < config_.max_keyframes; ++i) {
    const Keyframe& kf = keyframes_[static_cast<std::size_t>(i)];
    if (!kf.used) continue;
    const double d = (kf.center() - center).squaredNorm();
    if (!best.valid() || d < best_d) {
      best = KeyframeSlot(i);
      best_d = d;
    }
  }
  return best;
}

KeyframeSlot Map::farthestKeyframe(const Eigen::Vector3d& center) const {
  KeyframeSlot best;
  double best_d = -1.0;
  for (int i = 0; i < config_.max_keyframes; ++i) {
    const Keyframe& kf = keyframes_[static_cast<std::size_t>(i)];
    if (!kf.used) continue;
    const double d = (kf.center() - center).squaredNorm();
    if (d > best_d) {
      best = KeyframeSlot(i);
      best_d = d;
    }
  }
  return best;
}

KeyframeSlot Map::findKeyframe(FrameId frame_id) const {
  for (int i = 0; i < config_.max_keyframes; ++i) {
    const Keyframe& kf = keyframes_[static_cast<std::size_t>(i)];
    if (kf.used && kf.frame_id == frame_id) return KeyframeSlot(i);
  }
  return KeyframeSlot();
}

KeyframeSlot Map::addKeyframe(FrameId frame_id, std::int64_t t_ns, const SE3& T_w_c,
                              const vision::ImagePyramid& pyramid) {
  if (n_keyframes_ == config_.max_keyframes) removeKeyframe(farthestKeyframe(T_w_c.translation()));
  for (int i = 0; i < config_.max_keyframes; ++i) {
    Keyframe& kf = keyframes_[static_cast<std::size_t>(i)];
    if (kf.used) continue;
    if (!kf.pyramid.copyFrom(pyramid)) return KeyframeSlot();
    kf.frame_id = frame_id;
    kf.t_ns = t_ns;
    kf.T_w_c = T_w_c;
    kf.points.clear();
    kf.used = true;
    ++n_keyframes_;
    return KeyframeSlot(i);
  }
  return KeyframeSlot();
}

void Map::removeKeyframe(KeyframeSlot slot) {
  if (!isKeyframe(slot)) return;
  Keyframe& kf = keyframe(slot);
  for (PointId pid : kf.points) {
    MapPoint& p = point(pid);
    int k = 0;
    for (int i = 0; i < p.n_obs; ++i) {
      if (p.obs[static_cast<std::size_t>(i)].keyframe != slot)
        p.obs[static_cast<std::size_t>(k++)] = p.obs[static_cast<std::size_t>(i)];
    }
    p.n_obs = k;
  }
  // Free the points that lost their last observation; their list entries were only here.
  for (PointId pid : kf.points) {
    MapPoint& p = point(pid);
    if (p.used && p.n_obs == 0) {
      p = MapPoint{};
      free_points_.push_back(pid);
    }
  }
  kf.points.clear();
  kf.used = false;
  --n_keyframes_;
}

PointId Map::addPoint(const Eigen::Vector3d& p_w, KeyframeSlot kf, const Eigen::Vector2f& px, int level) {
  if (free_points_.empty() || !isKeyframe(kf)) return kInvalidId;
  Keyframe& k = keyframe(kf);
  if (static_cast<int>(k.points.size()) >= config_.max_points_per_keyframe) return kInvalidId;
  const PointId id = free_points_.back();
  free_points_.pop_back();
  MapPoint& p = point(id);
  p = MapPoint{};
  p.used = true;
  p.p_w = p_w;
  p.obs[0] = Observation{kf, px, static_cast<std::int8_t>(level)};
  p.n_obs = 1;
  k.points.push_back(id);
  return id;
}

bool Map::addObservation(PointId id, KeyframeSlot kf, const Eigen::Vector2f& px, int level) {
  if (!isPoint(id) || !isKeyframe(kf)) return false;
  MapPoint& p = point(id);
  Keyframe& k = keyframe(kf);
  for (int i = 0; i < p.n_obs; ++i) {
    if (p.obs[static_cast<std::size_t>(i)].keyframe == kf) return false;
  }
  if (static_cast<int>(k.points.size()) >= config_.max_points_per_keyframe) return false;
  if (p.n_obs == kMaxObservations) {
    detachObservation(id, p.obs[0].keyframe);
    std::copy(p.obs.begin() + 1, p.obs.end(), p.obs.begin());
    --p.n_obs;
  }
  p.obs[static_cast<std::size_t>(p.n_obs++)] = Observation{kf, px, static_cast<std::int8_t>(level)};
  k.points.push_back(id);
  return true;
}

void Map::detachObservation(PointId id, KeyframeSlot kf) {
  if (!isKeyframe(kf)) return;
  auto& list = keyframe(kf).points;
  const auto it = std::find(list.begin(), list.end(), id);
  if (it != list.end()) {
    *it = list.back();
    list.pop_back();
  }
}

void Map::removePoint(PointId id) {
  if (!isPoint(id)) return;
  MapPoint& p = point(id);
  for (int i = 0; i < p.n_obs; ++i) detachObservation(id, p.obs[static_cast<std::size_t>(i)].keyframe);
  p = MapPoint{};
  free_points_.push_back(id);
}

}  // namespace flyvo::map
