#pragma once
// Reprojection and feature alignment (SVO stage 2): project the map's points into the
// current frame, keep at most one per grid cell, and refine each kept point's pixel with an
// 8x8 patch from the keyframe that saw it under the closest viewing angle, warped affinely
// into the current view (vision/feature_align.h). Cells are visited in a fixed shuffled
// order so the feature cap does not favour one part of the image. All buffers are sized by
// configure(); reproject() allocates nothing.

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/map/map.h"
#include "flyvo/vision/camera_f.h"
#include "flyvo/vision/feature_align.h"
#include "flyvo/vision/pyramid.h"

namespace flyvo::frontend {

struct ReprojectorConfig {
  int cell_px = 30;                 // grid cell edge, level-0 pixels
  int max_features = 150;           // matches returned at most
  int max_candidates_per_cell = 3;  // alignment attempts in one cell before giving up
  int border_px = 8;                // candidates closer than this to the image edge are skipped
  vision::Align2DConfig align;
  float max_align_rms = 40.0f;  // residual (grey levels) above which a match is refused
  float min_gain = 0.5f;        // photometric gain (current / reference) outside these
  float max_gain = 2.0f;        // bounds refuses the match
  int max_failures = 15;        // a point failing this often, and more than 3x its successes, is removed
};

struct FeatureMatch {
  map::PointId point = map::kInvalidId;
  Eigen::Vector2f px = Eigen::Vector2f::Zero();  // level-0 pixel in the current frame
  int level = 0;                                 // the pyramid level the alignment ran at
};

struct ReprojectStats {
  int candidates = 0;  // points that projected inside the image
  int attempts = 0;    // feature alignments run
  int matches = 0;
  int removed_points = 0;
  // Why attempts failed.
  int fail_warp = 0;      // no keyframe view, degenerate warp, or patch outside the image
  int fail_converge = 0;  // alignment did not converge (or left the image)
  int fail_photo = 0;     // converged, but residual or gain out of bounds
  int align_iterations = 0;
};

class Reprojector {
 public:
  Status configure(const ReprojectorConfig& config, const CameraModel& cam, int max_points);
  const ReprojectorConfig& config() const { return config_; }
  // Project only points inside the pinhole field of the camera (vision::inPinholeField): a
  // distorted camera's rim is then left out. Off after configure().
  void setPinholeFieldOnly(bool on) { pinhole_field_only_ = on && cam_.distortion != DistortionModel::kNone; }

  // frame_id must differ from call to call (it marks points already projected this frame).
  ReprojectStats reproject(map::Map& map, const vision::ImagePyramid& cur, const SE3& T_c_w, std::uint64_t frame_id,
                           std::span<FeatureMatch> out);

  // Refines one point against one keyframe observation (used by reproject; exposed for
  // tests). *px_cur holds the predicted level-0 pixel and receives the refined one.
  bool matchPoint(const map::Map& map, const map::MapPoint& point, const vision::ImagePyramid& cur, const SE3& T_c_w,
                  Eigen::Vector2f* px_cur, int* level, ReprojectStats* stats = nullptr);

 private:
  struct Candidate {
    map::PointId point;
    Eigen::Vector2f px;
  };

  ReprojectorConfig config_;
  CameraModel cam_;
  vision::CameraF cam_f_;  // the lens in float, for the per-point projection and warp
  bool pinhole_field_only_ = false;
  int cols_ = 0;
  int rows_ = 0;
  std::vector<Candidate> candidates_;  // by projection order
  std::vector<Candidate> sorted_;      // grouped by cell
  std::vector<int> cell_of_candidate_;
  std::vector<int> cell_start_;  // cols*rows + 1 prefix sums
  std::vector<int> cell_order_;  // fixed shuffled visiting order
};

}  // namespace flyvo::frontend
