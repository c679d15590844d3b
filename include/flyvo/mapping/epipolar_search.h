#pragma once
// The depth filter's measurement: a direct search for a seed along its epipolar segment in a
// new frame. The seed's inverse-depth interval mu +- 2 sigma projects to a segment; an 8x8
// template, warped affinely from the seed's reference patch, is scored by ZMSSD at every
// step along it (on the search level the warp's scale picks), the best position is refined
// to sub-pixel along the line, and the match is triangulated against the reference ray.
// Distorted cameras are followed through the lens model: the segment is sampled on the
// z = 1 plane and projected, so a curved epipolar line stays a line of samples.
//
// Pose convention: T_w_cur maps current-camera points into the world; T_cur_ref maps
// reference-camera points into the current camera.

#include <array>
#include <cstdint>
#include <span>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/mapping/depth_filter_config.h"
#include "flyvo/mapping/seed.h"
#include "flyvo/vision/camera_f.h"

namespace flyvo::mapping {

// The affinely warped 8x8 template of a seed's last search and what the search derives from
// it. At 70 Hz the warp of consecutive frames differs by a few thousandths, so the next search
// reuses it while the warp stays within DepthFilterConfig::template_reuse_tolerance.
struct SearchTemplate {
  static constexpr int kArea = 64;
  int level = -1;                                       // search level it was warped for; -1: empty
  Eigen::Matrix2f A_ref_cur = Eigen::Matrix2f::Zero();  // the warp it was made with
  std::array<float, kArea> tmpl{};                      // row-major
  std::array<float, kArea> gx{};                        // central differences of the warped patch
  std::array<float, kArea> gy{};
  std::array<std::uint8_t, kArea> tmpl8{};  // rounded, for the integer ZMSSD scan
  std::int32_t sum_ref = 0;
  std::int32_t sumsq_ref = 0;
  // Sums of tmpl, tmpl * gx and tmpl * gy: the template's share of the sub-pixel moments.
  double sum_tmpl = 0.0;
  double sum_tmpl_gx = 0.0;
  double sum_tmpl_gy = 0.0;
};

// Outcome of one epipolar search.
enum class SearchResult {
  kFound,
  kNotVisible,  // the depth interval does not project into the current image
  kLowBaseline,
  kTooLong,       // the epipolar segment exceeds max_epipolar_length_px
  kWarpFailed,    // affine warp not computable or leaves the stored reference patch
  kNoMatch,       // best ZMSSD above threshold
  kRefineFailed,  // sub-pixel refinement left the image or did not converge
  kTriangulationFailed,
};

const char* searchResultName(SearchResult r);

struct EpipolarMatch {
  Eigen::Vector2d px_cur = Eigen::Vector2d::Zero();  // level 0, sub-pixel
  int search_level = 0;
  double depth = 0.0;            // along the reference bearing (depth = |p_ref|), m
  double zmssd = 0.0;            // best integer-position score
  bool template_reused = false;  // the search matched with the seed's previous template
};

class EpipolarSearch {
 public:
  // `config` and `camera` must be valid (DepthFilter::create checks them).
  EpipolarSearch(const DepthFilterConfig& config, const CameraModel& camera);

  // Searches the seed's inverse-depth interval mu +- 2 sigma along its epipolar segment in the
  // current frame. Does not modify the seed. `reuse` is the seed's template from its last
  // search: used when the warp is within template_reuse_tolerance of the one it was made with,
  // rebuilt otherwise. Without it the template is built for this search only. No allocation.
  [[nodiscard]] SearchResult find(const Seed& seed, std::span<const ImageView8> pyramid, const SE3& T_w_cur,
                                  EpipolarMatch* match, SearchTemplate* reuse = nullptr) const;

 private:
  // The stages of find(), in order.
  struct Segment;
  struct Samples;
  struct Best;
  SearchResult projectSegment(const Seed& seed, const SE3& T_w_cur, Segment* seg) const;
  SearchResult prepareTemplate(const Seed& seed, const Segment& seg, int n_levels, SearchTemplate* t,
                               bool* reused) const;
  Samples samplesAt(const Segment& seg, int level) const;
  bool sampleAt(const Samples& line, int i, Eigen::Vector2d* px0) const;
  bool scan(const SearchTemplate& t, const ImageView8& img, const Samples& line, Best* best) const;
  Eigen::Vector2d lineDirection(const Segment& seg, const Samples& line, int sample) const;
  bool refine(const SearchTemplate& t, const ImageView8& img, const Eigen::Vector2d& dir, const Best& best,
              Eigen::Vector2d* u) const;
  SearchResult triangulate(const Seed& seed, const Segment& seg, EpipolarMatch* match) const;

  DepthFilterConfig config_;
  CameraModel camera_;
  // The same camera in float, for the projections of every search (the segment ends, the
  // warp's three points): level-0 pixels to ~1e-4 px, far below the search step.
  vision::CameraF camera_f_;
};

}  // namespace flyvo::mapping
