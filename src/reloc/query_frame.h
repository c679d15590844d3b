#pragma once
// What the relocaliser's stages share about one query: the lost frame's features, and the
// 2-D/3-D pairs of the candidate being verified. Sized once by create(); reused per query.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc {

struct QueryFrame {
  OrbFeatures feats;
  BowVector bow;
  FeatureVector direct;               // used when direct_index_level > 0
  std::vector<Eigen::Vector2d> uv;    // query pixels
  std::vector<Eigen::Vector2d> norm;  // unprojected to the z = 1 plane
  std::vector<std::uint8_t> norm_ok;

  int size() const { return feats.size(); }
};

// Pairs of a world point and where the query sees it; the first n of each array are one
// set. Structure of arrays, so PnP reads object and image in place.
struct Correspondences {
  std::vector<Eigen::Vector3d> object;  // world points
  std::vector<Eigen::Vector2d> image;   // the query's corner on the z = 1 plane
  std::vector<Eigen::Vector2d> uv;      // the same corner's pixel
  std::vector<std::int32_t> entry;      // the map point's store entry (when the set keeps it)
};

}  // namespace flyvo::reloc
