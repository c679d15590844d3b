#pragma once
// FAST-9 corners kept one per grid cell, best Shi-Tomasi score first, capped in number.
// The detector runs FAST on several pyramid levels; a corner found at level l competes for
// the cell that holds its level-0 position. All storage is sized by configure(); detect()
// allocates nothing.

#include <cstdint>
#include <span>
#include <vector>

#include "flyvo/core/status.h"
#include "flyvo/vision/pyramid.h"

namespace flyvo::vision {

struct Corner {
  float u = 0.0f;  // level-0 pixel coordinates
  float v = 0.0f;
  float score = 0.0f;  // Shi-Tomasi (smaller eigenvalue of the 8x8 structure tensor)
  int level = 0;       // pyramid level where it was detected
};

struct FastGridConfig {
  int width = 752;
  int height = 480;
  int cell_px = 25;         // grid cell edge at level 0, pixels
  int max_corners = 300;    // cap on the returned count
  int threshold = 20;       // FAST intensity threshold, grey levels
  int levels = 3;           // pyramid levels searched (0..levels-1)
  float min_score = 20.0f;  // Shi-Tomasi score below which a corner is dropped
};

// FAST-9 segment test at (x, y) of img (needs a 3-pixel margin): true when 9 contiguous
// circle pixels are all brighter than centre + threshold or all darker than centre - threshold.
bool isFast9Corner(const ImageView8& img, int x, int y, int threshold);

// Smaller eigenvalue of the structure tensor of the 8x8 window centred at (x, y), with
// central-difference gradients, normalised per pixel. Needs a 5-pixel margin.
float shiTomasiScore(const ImageView8& img, int x, int y);

class FastGridDetector {
 public:
  Status configure(const FastGridConfig& config);
  const FastGridConfig& config() const { return config_; }
  int gridCols() const { return cols_; }
  int gridRows() const { return rows_; }
  int cellOf(float u, float v) const;

  // Cells marked occupied (e.g. already holding a tracked feature) get no new corner.
  // The marks persist until resetOccupancy().
  void resetOccupancy();
  void setOccupied(float u, float v);

  // Writes up to min(out.size(), max_corners) corners, strongest first; returns the count.
  int detect(const ImagePyramid& pyramid, std::span<Corner> out);

 private:
  FastGridConfig config_;
  int cols_ = 0;
  int rows_ = 0;
  std::vector<Corner> best_;              // one slot per cell, score 0 = empty
  std::vector<std::uint8_t> occupied_;    // one flag per cell
  std::vector<std::int32_t> candidates_;  // pretest survivors of one row (level-0 width)
};

}  // namespace flyvo::vision
