#pragma once
// OrbExtractor's insides, shared by its three files: orb.cpp (set-up, extract), orb_detect.cpp
// (pyramid, FAST, Harris ranking, selection) and orb_describe.cpp (smoothing, orientation,
// steered BRIEF tests).

#include <array>
#include <cstdint>
#include <vector>

#include "flyvo/core/image.h"
#include "flyvo/reloc/orb.h"

namespace flyvo::reloc {

// The descriptor patch is 31 px; corners closer than kEdgeThreshold to a level's border are
// dropped, which leaves room for the steered pattern (kPatternReach), the smoothing around it
// and the orientation disc.
inline constexpr int kPatchSize = 31;
inline constexpr int kHalfPatch = kPatchSize / 2;
inline constexpr int kEdgeThreshold = kPatchSize;
// The pattern's points are uniform over the 31 x 31 patch (BRIEF's G I): spread tests are less
// correlated than Gaussian ones (G II) crowding the centre, which once steered mostly measure
// the same central gradient; on the revisit flight's kidnaps G II let ~10x more wrong
// candidates through the putative matching. Rotated, a point reaches 15 sqrt 2 < 22 px out.
inline constexpr int kPatternReach = 22;
inline constexpr int kPairs = 256;
inline constexpr int kAngleBins = 30;  // 12 degrees each
// Smoothing: [1 2 3 4 5 4 3 2 1] along rows and columns (two 5-box passes each way, sigma 2 as
// ORB's Gaussian), so a sample reads 4 px around it.
inline constexpr int kSmoothRadius = 4;
inline constexpr int kDiscSpan = 2 * kHalfPatch + 2;  // the orientation disc's rows, padded to 32
static_assert(kPatternReach + kSmoothRadius < kEdgeThreshold, "the steered pattern's samples must be smoothed pixels");

struct Detection {
  std::int64_t score = 0;  // 25 x Harris response (k = 0.04), exact
  std::int16_t x = 0;      // level pixels
  std::int16_t y = 0;
  std::int16_t level = 0;
};

struct OrbExtractor::Impl {
  struct Level {
    int width = 0;
    int height = 0;
    // Level-0 pixels per pixel of this level; a level pixel x is at (x + 0.5) scale - 0.5
    // at level 0 (pixel centres, as the resampling below). A float, so the product with a
    // pixel index is exact in double and nothing depends on whether the compiler fuses it.
    float scale = 1.0f;
    Image8 image;    // levels >= 1 (level 0 is the caller's image)
    int budget = 0;  // extra corners kept from this level
    // Bilinear resampling from the level below (scale_factor != 2): per column, the left
    // source pixel and the right one's weight in 1/1024; per row the same.
    std::vector<std::int32_t> x0, y0;
    std::vector<std::uint16_t> wx, wy;
  };
  std::vector<Level> levels;
  bool half_sample = false;
  // The coarsest level large enough to hold a corner clear of kEdgeThreshold; coarser ones
  // are neither built nor searched.
  int top_level = 0;

  // Steered pattern: per angle bin, the offsets of the 2 x 256 points into the smoothed
  // buffer (row stride smooth_stride).
  std::vector<std::int32_t> steered;
  // Orientation-bin boundaries: the unit vector at 12k degrees, times 2^15.
  std::array<std::int64_t, kAngleBins + 1> bin_cos{}, bin_sin{};
  // Per disc row |dy|, over the span dx = -15..16: dx inside the disc, else 0; and 1 inside.
  std::array<std::array<std::int16_t, kDiscSpan>, kHalfPatch + 1> disc_x{}, disc_in{};

  // Smoothing: one level at a time, in two level-0-sized buffers (rows of the pass along x,
  // then the result) and one for the first column pass.
  int smooth_stride = 0;
  std::vector<std::uint16_t> smooth_a, smooth_b, smooth_row;
  std::vector<std::uint32_t> blend;  // the resampling's row blend, level-0 wide

  // FAST with non-max suppression over three rows of scores (0 = no corner).
  std::vector<std::int32_t> pretest;
  std::array<std::vector<std::int32_t>, 3> ring_score;
  std::array<std::vector<std::int32_t>, 3> ring_xs;
  std::array<int, 3> ring_n{};
  std::vector<Detection> level_dets;  // one level's survivors, compacted to its budget when full
  std::vector<Detection> detected;    // all levels' kept corners
  // Per output feature, its pixel at its own level.
  std::vector<std::array<std::int16_t, 2>> feature_px;

  // Given-corner lookup for the duplicate test: a grid of min_distance_px cells.
  int grid_cell = 1, grid_cols = 0, grid_rows = 0;
  std::vector<std::int32_t> grid_head;
  std::vector<std::int32_t> grid_next;

  ImageView8 levelView(const ImageView8& base, int l) const {
    return l == 0 ? base : levels[static_cast<std::size_t>(l)].image.view();
  }
  // create(): the pyramid's sizes, resampling tables and budgets; the steered pattern, the
  // orientation bins and the disc.
  void initLevels(const OrbExtractorConfig& config);
  void initDescriptorTables(const OrbExtractorConfig& config);
  // extract(): the detected corners, strongest first, after the n_given given ones in *out
  // (those closer than min_distance_px to a given one are left out); then every feature's
  // orientation and descriptor, on levels 0..top_used.
  void addDetections(const ImageView8& image, const OrbExtractorConfig& config, int n_given, OrbFeatures* out);
  void describeAll(const ImageView8& image, int top_used, OrbFeatures* out);

  void buildPyramid(const ImageView8& base, int top_level);
  void detectLevel(const ImageView8& img, int level, int threshold);
  void keepBest(std::size_t budget);
  void smoothLevel(const ImageView8& img, int y_begin, int y_end);
  int angleBin(const ImageView8& img, int x, int y) const;
  OrbDescriptor describe(int x, int y, int bin) const;
};

}  // namespace flyvo::reloc
