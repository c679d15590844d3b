#pragma once
// Guided matching (ORB-SLAM's search by projection): once a candidate gives a first pose, the
// map points of the keyframes nearest to it are projected into the query and each is matched
// by descriptor against the query's corners within guided_radius_px. The query's corners are
// bucketed into a grid once per query, so a projection looks at a few cells only. Buffers are
// sized by the constructor; matching allocates nothing.

#include <cstdint>
#include <utility>
#include <vector>

#include "flyvo/camera/camera_model.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/reloc/relocaliser.h"
#include "keyframe_store.h"
#include "query_frame.h"

namespace flyvo::reloc {

class GuidedMatcher {
 public:
  // Borrows config and camera for its lifetime.
  GuidedMatcher(const RelocaliserConfig& config, const CameraModel& camera);

  // Buckets the query's corners into grid cells.
  void buildGrid(const QueryFrame& query);
  // Writes into *out the pairs found by projecting, with T_c_w, the map points of the
  // guided_keyframes keyframes nearest to it (the candidate always among them); returns how
  // many. Needs buildGrid() on the same query first.
  int match(const SE3& T_c_w, int candidate_slot, const QueryFrame& query, const KeyframeStore& store,
            Correspondences* out);

 private:
  static constexpr int kGridCellPx = 16;
  const RelocaliserConfig& config_;
  const CameraModel& camera_;
  int grid_cols_ = 0, grid_rows_ = 0;
  std::vector<std::int32_t> grid_start_;  // cells + 1
  std::vector<std::int32_t> grid_items_;  // query corner indices, by cell
  std::vector<std::pair<double, int>> near_;
  // Per query corner, the best map point found so far.
  std::vector<int> dist_;
  std::vector<Eigen::Vector3d> p_w_;
  std::vector<std::int32_t> entry_;
};

}  // namespace flyvo::reloc
