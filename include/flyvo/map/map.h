#pragma once
// The tracker's map: a fixed-capacity window of keyframes (each with its own image pyramid),
// addressed by KeyframeSlot, and a fixed pool of 3-D points addressed by index handles. Every
// point records where it was observed: which keyframe, at which level-0 pixel and pyramid
// level. All storage is
// sized by configure(); adding and removing keyframes, points and observations afterwards
// allocates nothing. Single writer (the tracker); not thread-safe.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "flyvo/core/frame_id.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/vision/pyramid.h"

namespace flyvo::map {

using PointId = std::int32_t;
inline constexpr PointId kInvalidId = -1;
inline constexpr int kMaxObservations = 8;

// A slot of the keyframe window. Slots are recycled as keyframes come and go, so a slot names
// a keyframe only while the map holds it; across time and modules (the depth filter's seeds,
// the relocaliser's database) a keyframe is named by the id of the frame it was made from,
// Keyframe::frame_id. The two cannot be mixed up: a slot is not an integer.
struct KeyframeSlot {
  std::int32_t index = -1;  // -1: none

  constexpr KeyframeSlot() = default;
  constexpr explicit KeyframeSlot(std::int32_t i) : index(i) {}
  constexpr bool valid() const { return index >= 0; }
  friend constexpr bool operator==(KeyframeSlot, KeyframeSlot) = default;
};

struct Observation {
  KeyframeSlot keyframe;
  Eigen::Vector2f px = Eigen::Vector2f::Zero();  // level-0 pixel in that keyframe
  std::int8_t level = 0;                         // pyramid level it was found at
};

struct MapPoint {
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();
  std::array<Observation, kMaxObservations> obs{};
  int n_obs = 0;
  // Book-keeping for the reprojection stage.
  std::uint64_t last_projected_frame = 0;
  std::uint64_t last_refined_frame = 0;
  int n_failed_matches = 0;
  int n_matches = 0;
  bool used = false;
};

struct Keyframe {
  FrameId frame_id;  // the frame it was made from
  std::int64_t t_ns = 0;
  SE3 T_w_c;
  vision::ImagePyramid pyramid;
  std::vector<PointId> points;  // capacity fixed at configure; points observed here
  bool used = false;

  Eigen::Vector3d center() const { return T_w_c.translation(); }
};

struct MapConfig {
  int max_keyframes = 10;
  int max_points = 4000;
  int max_points_per_keyframe = 400;
  int width = 752;
  int height = 480;
  int pyramid_levels = 5;
};

// What configure() may allocate at most: every keyframe's pyramid (its size is the camera's,
// so no range in the schema can bound it alone), the points and the per-keyframe point lists.
inline constexpr std::int64_t kMaxMapBytes = std::int64_t{1} << 30;

class Map {
 public:
  // Invalid, before anything is allocated, when the pools would take more than kMaxMapBytes.
  Status configure(const MapConfig& config);
  // Bytes configure() allocates for `config`: the keyframes with their pyramids, the points.
  static std::size_t bytes(const MapConfig& config);
  const MapConfig& config() const { return config_; }

  // Removes every keyframe and point; capacity is kept.
  void clear();

  // Stores a copy of `pyramid` in a free slot. When the window is full, the keyframe
  // farthest from T_w_c is dropped first (with its observations; points left without any
  // are freed). Returns the new slot (invalid if the pyramid could not be copied).
  KeyframeSlot addKeyframe(FrameId frame_id, std::int64_t t_ns, const SE3& T_w_c, const vision::ImagePyramid& pyramid);
  void removeKeyframe(KeyframeSlot kf);

  // A new point observed in keyframe kf. kInvalidId when the pool or the keyframe's list is full.
  PointId addPoint(const Eigen::Vector3d& p_w, KeyframeSlot kf, const Eigen::Vector2f& px, int level);
  // Adds an observation; when the point already holds kMaxObservations, the oldest goes.
  // False if the keyframe's point list is full or the point is already observed there.
  bool addObservation(PointId id, KeyframeSlot kf, const Eigen::Vector2f& px, int level);
  void removePoint(PointId id);

  MapPoint& point(PointId id) { return points_[static_cast<std::size_t>(id)]; }
  const MapPoint& point(PointId id) const { return points_[static_cast<std::size_t>(id)]; }
  Keyframe& keyframe(KeyframeSlot kf) { return keyframes_[static_cast<std::size_t>(kf.index)]; }
  const Keyframe& keyframe(KeyframeSlot kf) const { return keyframes_[static_cast<std::size_t>(kf.index)]; }
  bool isKeyframe(KeyframeSlot kf) const {
    return kf.index >= 0 && kf.index < config_.max_keyframes && keyframes_[static_cast<std::size_t>(kf.index)].used;
  }
  bool isPoint(PointId id) const {
    return id >= 0 && id < config_.max_points && points_[static_cast<std::size_t>(id)].used;
  }

  int numKeyframes() const { return n_keyframes_; }
  int numPoints() const { return config_.max_points - static_cast<int>(free_points_.size()); }
  int maxKeyframes() const { return config_.max_keyframes; }

  // Slot of the held keyframe whose centre is nearest to / farthest from `center` (invalid
  // when there is none).
  KeyframeSlot nearestKeyframe(const Eigen::Vector3d& center) const;
  KeyframeSlot farthestKeyframe(const Eigen::Vector3d& center) const;
  // Slot of the held keyframe made from frame `frame_id` (invalid when it is not held).
  KeyframeSlot findKeyframe(FrameId frame_id) const;

 private:
  void detachObservation(PointId id, KeyframeSlot kf);

  MapConfig config_;
  std::vector<Keyframe> keyframes_;
  std::vector<MapPoint> points_;
  std::vector<PointId> free_points_;  // stack, capacity max_points
  int n_keyframes_ = 0;
};

}  // namespace flyvo::map
