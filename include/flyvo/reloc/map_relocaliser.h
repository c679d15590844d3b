#pragma once
// The relocaliser as the mapper sees it (mapping::RelocaliserPort): owns the vocabulary and
// the Relocaliser, indexes the map's keyframes as the mapper receives them, and answers lost
// frames with a pose and the 2-D/3-D inliers the tracker rebuilds its map from.
//
// Runs on the mapper thread only (OpenCV's RANSAC allocates in a query: never on the tracker's;
// indexing a keyframe allocates nothing).

#include <memory>
#include <string>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/mapping/mapper.h"
#include "flyvo/reloc/relocaliser.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc {

struct MapRelocaliserStats {
  std::uint64_t keyframes_added = 0;
  std::uint64_t keyframes_refused = 0;  // too few describable points, etc.
  std::uint64_t queries = 0;
  std::uint64_t successes = 0;
};

class MapRelocaliser final : public mapping::RelocaliserPort {
 public:
  // `camera` is the tracker's camera (trackingCamera()), the camera of the mapper's images.
  static Result<std::unique_ptr<MapRelocaliser>> create(const RelocaliserConfig& config,
                                                        const std::string& vocabulary_path, const CameraModel& camera);

  void addKeyframe(FrameId keyframe_id, const ImageView8& img, const SE3& T_w_c, std::span<const Eigen::Vector2f> px,
                   std::span<const Eigen::Vector3d> p_w) override;
  void clear() override;
  void relocalise(const ImageView8& img, mapping::RelocMsg* out) override;

  const MapRelocaliserStats& stats() const { return stats_; }
  const RelocResult& lastResult() const { return last_; }
  const Relocaliser& relocaliser() const { return *reloc_; }

 private:
  MapRelocaliser() = default;
  std::unique_ptr<Vocabulary> vocabulary_;
  std::unique_ptr<Relocaliser> reloc_;
  MapRelocaliserStats stats_;
  RelocResult last_;
};

}  // namespace flyvo::reloc
