#pragma once
// ORB features for relocalisation: 256-bit binary descriptors at the tracker's own corners,
// topped up with extra ORB corners to a fixed count.
//
// flyvo's own ORB (oriented FAST and steered BRIEF, after Rublee et al. 2011), not cv::ORB:
//   pyramid      exact 2x2 averaging for scale_factor 2 (vision::halfSample), else fixed-point
//                bilinear resampling of each level from the one below, pixel centres aligned
//   detection    FAST-9 (vision's segment test) on each level from extra_min_level up, 3x3
//                non-max suppression on FAST's sum-of-differences score, then the strongest
//                by Harris response (8x8 structure tensor, k = 0.04) within a per-level budget
//                geometric in 1 / scale_factor, as cv::ORB's
//   orientation  intensity centroid over the disc of radius 15, quantised to 30 bins of 12 deg
//   descriptor   256 tests between points of a pattern drawn once from a fixed-seed PRNG
//                (uniform over the 31 x 31 patch: BRIEF's G I, less correlated once steered
//                than Gaussian G II), steered by the bin's angle (rotated copies made in
//                create()), on the level smoothed by a separable [1 2 3 4 5 4 3 2 1] kernel
//                (sigma 2) over the rows that need it.
// Every step past create() is integer arithmetic in a fixed order (level-0 coordinates are
// exact products in double), so the features and bits are the same on x86-64 and aarch64 and
// with any compiler; the pattern and bin tables come from libm's cos/sin once, rounded to
// integers. extract() allocates nothing: create() sizes every buffer.
//
// The descriptor is a plain std::array of four 64-bit words so that keyframes can store it in
// fixed pools and the vocabulary can compare it with four popcounts: test i is bit i % 64 of
// word i / 64.

#include <array>
#include <bit>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "flyvo/core/image.h"
#include "flyvo/core/status.h"

namespace flyvo::reloc {

using OrbDescriptor = std::array<std::uint64_t, 4>;

namespace detail {
// Per-byte bit counts of x (each byte 0..8), the first three steps of the SWAR popcount.
inline std::uint64_t byteCounts(std::uint64_t x) {
  x = x - ((x >> 1) & 0x5555555555555555ull);
  x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
  return (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0Full;
}
}  // namespace detail

inline int hammingDistance(const OrbDescriptor& a, const OrbDescriptor& b) {
#if defined(__POPCNT__) || defined(__aarch64__)
  return std::popcount(a[0] ^ b[0]) + std::popcount(a[1] ^ b[1]) + std::popcount(a[2] ^ b[2]) +
         std::popcount(a[3] ^ b[3]);
#else
  // The generic x86-64 ISA has no popcnt and std::popcount becomes a libgcc call per word;
  // summing the four words' byte counts (each byte <= 32), folding bytes into 16-bit lanes
  // (<= 64) and adding the lanes with one multiply (total <= 256 fits 16 bits) is faster.
  const std::uint64_t bytes = detail::byteCounts(a[0] ^ b[0]) + detail::byteCounts(a[1] ^ b[1]) +
                              detail::byteCounts(a[2] ^ b[2]) + detail::byteCounts(a[3] ^ b[3]);
  const std::uint64_t lanes = (bytes & 0x00FF00FF00FF00FFull) + ((bytes >> 8) & 0x00FF00FF00FF00FFull);
  return static_cast<int>((lanes * 0x0001000100010001ull) >> 48);
#endif
}

// The nearest and second-nearest distance offered so far, and the index of the nearest: the
// ratio test's two terms. Both start at INT_MAX unless a caller starts them at its own bound.
struct Best2 {
  int best = std::numeric_limits<int>::max();
  int second = std::numeric_limits<int>::max();
  int index = -1;
  void offer(int d, int i) {
    if (d < best) {
      second = best;
      best = d;
      index = i;
    } else if (d < second) {
      second = d;
    }
  }
};

// A corner in level-0 pixel coordinates (pixel centres at integers, as cv::KeyPoint).
struct Corner {
  float x = 0.0f;
  float y = 0.0f;
};

struct OrbFeature {
  float x = 0.0f;  // level-0 pixels
  float y = 0.0f;
  float angle_deg = 0.0f;  // the centre of the orientation bin the descriptor was steered by
  float response = 0.0f;   // Harris response of an extra corner (0 for a given one)
  std::int16_t level = 0;  // pyramid octave the descriptor was computed at
  // Index into the caller's `given` corners, or -1 for an extra corner found here.
  std::int32_t given_index = -1;
};

struct OrbExtractorConfig {
  int max_features = 500;  // fixed count: given corners first, extra ORB corners after
  int levels = 8;          // ORB pyramid levels for the extra corners
  float scale_factor = 1.2f;
  int fast_threshold = 20;
  // Extra corners closer than this (level-0 px) to a given corner are duplicates and dropped.
  float min_distance_px = 3.0f;
  // Extra corners come from this pyramid level up (0: every level). Where the given corners
  // already cover level 0, 1 skips FAST on the largest image, most of the detection's cost.
  int extra_min_level = 0;
  int width = 0;  // image size the extractor is configured for
  int height = 0;

  // Names the first field out of range.
  Status validate() const;
};

// Fixed-capacity output: sized once (capacity = max_features), refilled per keyframe.
struct OrbFeatures {
  explicit OrbFeatures(int capacity = 0) { reserve(capacity); }
  void reserve(int capacity) {
    features.reserve(static_cast<std::size_t>(capacity));
    descriptors.reserve(static_cast<std::size_t>(capacity));
  }
  int size() const { return static_cast<int>(features.size()); }
  std::vector<OrbFeature> features;
  std::vector<OrbDescriptor> descriptors;  // descriptors[i] belongs to features[i]
};

// Not thread-safe: one extractor per thread. Fixed memory: create() allocates the pyramid, the
// smoothing and detection buffers (about 4 bytes a level-0 pixel plus the coarser levels) and
// the steered pattern (61 KB); extract() allocates nothing.
class OrbExtractor {
 public:
  static Result<std::unique_ptr<OrbExtractor>> create(const OrbExtractorConfig& config);
  ~OrbExtractor();
  OrbExtractor(const OrbExtractor&) = delete;
  OrbExtractor& operator=(const OrbExtractor&) = delete;

  const OrbExtractorConfig& config() const { return config_; }

  // Describes `given` corners (those within the ORB patch border are skipped; the survivors
  // keep their index in OrbFeature::given_index), then adds the strongest extra ORB corners
  // until max_features. `out` must have capacity >= max_features. Results are deterministic
  // and the same on every platform.
  Status extract(ImageView8 image, std::span<const Corner> given, OrbFeatures* out);

 private:
  struct Impl;
  explicit OrbExtractor(const OrbExtractorConfig& config);
  OrbExtractorConfig config_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flyvo::reloc
