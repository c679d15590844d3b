#pragma once
// The synthetic Mars-analogue renderer: flyvo's built-in dataset and its source of exact
// ground truth.
//
//   Terrain   a periodic procedural height field + pre-shaded radiance texture (mip-mapped),
//             generated once from a seed with integer hashing only (no std::rand, no
//             std:: distributions, no libm in the generator), so the same seed gives the same
//             bits on x86 and ARM.
//   Renderer  per-pixel ray casting through a CameraModel (bearings precomputed once per
//             camera, distortion included) into a caller-given image and optional z-depth.
//             Allocates only in create(); render() allocates nothing.
//   Scenario  smooth (C1 or better) body trajectories T_w_b(t): hover, survey, orbit,
//             aggressive, revisit, loop. The camera sits at T_w_b * T_flu_cam and looks down.
//   writeSequence  a whole EuRoC/ASL folder (images, ground truth, optional depth) rendered
//             on several threads, byte-identical for a given config whatever the thread count.
//
// World frame: z up, terrain surface z = heightAt(x, y) with mean near 0. Body frame FLU
// (x forward, y left, z up). Camera frame: x right, y down, z along the optical axis.

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"

namespace flyvo::synth {

// ---------------------------------------------------------------------------------------------
// Terrain

namespace detail {
// Per slope tile, dilated over its 3x3 neighbours: slope bound and highest surface point.
struct TileBound {
  float slope;
  float ceiling;
};

// Flat single-precision view of a terrain for the renderer's inner loops; positions are in
// geometry-cell units with the origin wrapped into the first tile, so float keeps ~5 um.
struct MarchGrid {
  static constexpr int kMaxMips = 16;
  const float* height = nullptr;  // hsize x hsize, row-major
  int hsize = 0;
  int hmask = 0;
  float hcell_m = 0.0f;
  const TileBound* tiles = nullptr;  // tiles x tiles
  int tiles_per_side = 0;
  int tile_mask = 0;
  int tile_cells_log2 = 0;  // a slope tile is 2^this geometry cells
  float tile_m = 0.0f;
  const float* fine_ceiling = nullptr;  // fine x fine
  int fine_per_side = 0;
  int fine_mask = 0;
  int fine_log2 = 0;
  float fine_m = 0.0f;
  float top_m = 0.0f;  // above every surface point
  float max_slope = 0.0f;
  double period_m = 0.0;
  double inv_hcell = 0.0;
  float texels_per_cell = 0.0f;  // radiance texels per geometry cell (a power of two)
  float texels_per_m = 0.0f;
  int mip_count = 0;
  const std::uint8_t* mip[kMaxMips] = {};
  int mip_size[kMaxMips] = {};
};
}  // namespace detail

struct TerrainConfig {
  std::uint64_t seed = 1;
  // The terrain is a square tile of 2^size_log2 texels that repeats with that period; the
  // default (4096 texels of 1 cm) is a 40.96 m tile, larger than every scenario's footprint.
  int size_log2 = 12;
  double texel_m = 0.01;           // radiance texel; the flights' ground sample distance is 1-2 cm
  int height_step_log2 = 1;        // geometry grid = every 2^n-th texel (default 2 cm)
  double relief_m = 1.5;           // amplitude of the largest relief octave (m)
  double crater_density = 1.0;     // multiplies the default crater counts (0 = none)
  double rock_density = 1.0;       // multiplies the default rock counts (0 = none)
  double max_rock_radius_m = 0.0;  // > 0: rock classes whose radius reaches above this are left out
  double albedo_contrast = 1.0;    // scales the albedo's deviation from its mean (< 1: a duller ground)
  int threads = 0;                 // generation threads; 0 = hardware concurrency
  // The surface is the plane z = 0, painted with the texture the relief, craters and rocks
  // would shade: a ground whose depth has a closed form, for tests measured against it.
  bool flat = false;

  // Names the first field out of range.
  Status validate() const;
};

class Terrain {
 public:
  // Generates the whole tile (allocates; takes ~1 s for the default size on 2 cores).
  static Result<std::unique_ptr<Terrain>> generate(const TerrainConfig& config);

  Terrain(const Terrain&) = delete;
  Terrain& operator=(const Terrain&) = delete;
  ~Terrain();

  const TerrainConfig& config() const { return config_; }
  double periodM() const { return period_m_; }
  // Surface height (m) at world (x, y): bilinear on the geometry grid, periodic.
  double heightAt(double x_m, double y_m) const;
  // Upper bound of |grad h| of the bilinear surface; rays step by it so they never tunnel.
  double maxSlope() const { return max_slope_; }
  // Bound of |grad h| over the 3x3 slope tiles around the one holding (x, y): valid for any
  // point within slopeTileM() of (x, y) horizontally. Lets rays take long steps over gentle
  // ground while staying safe next to steep rocks.
  double localSlopeBound(double x_m, double y_m) const;
  // Slope bound and highest surface point, both valid within slopeTileM() of (x, y).
  void localBounds(double x_m, double y_m, double* slope, double* ceiling) const;
  double slopeTileM() const { return tile_m_; }
  double minHeight() const { return min_h_; }
  double maxHeight() const { return max_h_; }
  // Shaded radiance in grey levels (0..255 at gain 1), trilinear over the mip chain;
  // lod = log2(footprint / texel).
  float radianceAt(double x_m, double y_m, float lod) const;
  int mipLevels() const { return static_cast<int>(mips_.size()); }

 private:
  friend class Renderer;
  struct Mip {
    int size = 0;  // texels per side (power of two)
    std::vector<std::uint8_t> texels;
  };
  explicit Terrain(const TerrainConfig& config);
  float bilinearMip(int level, double x_m, double y_m) const;

  TerrainConfig config_;
  double period_m_ = 0.0;
  double inv_texel_ = 0.0;
  int hsize_ = 0;  // geometry grid texels per side
  int hmask_ = 0;
  double hcell_m_ = 0.0;
  double inv_hcell_ = 0.0;
  std::vector<float> height_;  // hsize_ x hsize_, row-major (y rows)
  std::vector<Mip> mips_;
  double max_slope_ = 0.0;
  int tiles_ = 0;  // slope tiles per side
  int tile_mask_ = 0;
  double tile_m_ = 0.0;
  double inv_tile_m_ = 0.0;
  int tile_cells_log2_ = 0;
  std::vector<detail::TileBound> tile_bound_;  // tiles_ x tiles_
  // Highest surface point over each fine block's 3x3 neighbourhood (fine_per_side_^2).
  int fine_log2_ = 0;  // a fine block is 2^this geometry cells
  int fine_per_side_ = 0;
  std::vector<float> fine_ceiling_;
  double min_h_ = 0.0;
  double max_h_ = 0.0;
};

// ---------------------------------------------------------------------------------------------
// Rendering

// The default camera: EuRoC cam0 (flyvo/camera/presets.h).
CameraModel defaultCamera();

// Per-frame photometric settings. The same values (and the same noise_key) give the same bytes.
struct FrameParams {
  double gain = 1.0;            // multiplies the radiance (exposure x gain steps)
  double read_noise_dn = 0.0;   // Gaussian read noise sigma, grey levels
  double shot_dn_per_e = 0.0;   // shot noise: variance = signal * this (DN per electron); 0 = off
  std::uint64_t noise_key = 0;  // seeds the noise of this frame (e.g. hash of seed and index)
  float sky_dn = 0.0f;          // value of a pixel whose ray misses the terrain
};

class Renderer {
 public:
  // Borrows `terrain` for the renderer's lifetime. Precomputes every pixel's bearing and
  // allocates the blur accumulator; fails if the camera is invalid or a pixel cannot be
  // unprojected.
  static Result<std::unique_ptr<Renderer>> create(const Terrain& terrain, const CameraModel& camera);

  const CameraModel& camera() const { return camera_; }

  // Renders the view from T_w_c into `image` (camera size) and, when depth.data is set,
  // z-depth in metres (0 where the ray misses). No allocation. rows [row_begin, row_end) only,
  // so callers can split a frame over threads; the defaults do the whole frame.
  Status render(const SE3& T_w_c, const FrameParams& params, MutableImageView8 image, ImageViewT<float> depth = {},
                int row_begin = 0, int row_end = -1);

  // Motion blur: the average of the renders at each pose (sub-frames over the exposure),
  // noise added once. Depth is that of the middle pose. At most kMaxBlurSamples poses.
  static constexpr int kMaxBlurSamples = 32;
  Status renderBlurred(const SE3* T_w_c, int count, const FrameParams& params, MutableImageView8 image,
                       ImageViewT<float> depth = {});

  // Casts the ray of pixel (x, y) from T_w_c; returns the distance along the bearing (m),
  // or a negative value when it misses. For tests and tools, not per frame.
  double castPixel(const SE3& T_w_c, int x, int y, Eigen::Vector3d* hit_w = nullptr) const;
  // The same along any bearing of the camera frame (normalised here), such as a sub-pixel's.
  double castRay(const SE3& T_w_c, const Eigen::Vector3d& bearing_c, Eigen::Vector3d* hit_w = nullptr) const;

 private:
  Renderer(const Terrain& terrain, const CameraModel& camera);
  template <bool kAccumulate>
  void renderRows(const SE3& T_w_c, const FrameParams& params, MutableImageView8 image, ImageViewT<float> depth,
                  int row_begin, int row_end);
  Status checkViews(MutableImageView8 image, ImageViewT<float> depth) const;
  double castBearing(const SE3& T_w_c, const float* bearing_c, Eigen::Vector3d* hit_w) const;

  const Terrain& terrain_;
  detail::MarchGrid grid_;
  CameraModel camera_;
  std::vector<float> bearings_;   // 3 floats per pixel, unit norm, camera frame
  std::vector<float> footprint_;  // pixel angular size (rad) per pixel
  std::vector<float> accum_;      // blur accumulator, one float per pixel
};

// ---------------------------------------------------------------------------------------------
// Scenarios

// kRover: a ground rover with a downward camera (rover.cpp); kRoverTeam: two rovers on the
// same ground, written as two sequences (rover0/, rover1/); kLoop: a long flight with returns
// over places already seen, over a terrain that makes VO drift (scenarioTerrain()).
enum class ScenarioKind { kHover, kSurvey, kOrbit, kAggressive, kRevisit, kRover, kRoverTeam, kLoop };

const char* scenarioName(ScenarioKind kind);
// Accepts "hover", "survey", "orbit", "aggressive", "revisit", "rover", "rover_team", "loop";
// the error lists them.
Result<ScenarioKind> parseScenario(std::string_view name);
// Default flight length in seconds (survey: 60 s, one full 4-leg lawn-mower).
double defaultDurationS(ScenarioKind kind);
// The terrain a scenario flies over: `base`, except for the loop flight, which makes
// monocular odometry drift (coarser texture, higher relief, fewer craters and rocks).
TerrainConfig scenarioTerrain(ScenarioKind kind, TerrainConfig base);

// The camera on the body (EuRoC T_BS): looking straight down, image top = forward, 3 cm
// forward of and 5 cm below the body origin.
SE3 defaultT_flu_cam();
// The camera of a scenario: defaultT_flu_cam() for the flyers, roverT_flu_cam() for rovers.
SE3 defaultT_flu_cam(ScenarioKind kind);
// The rover's camera: looking straight down, image top = forward, kRoverCameraHeightM above
// the body origin (which rides on the ground) and 0.25 m forward of it.
inline constexpr double kRoverCameraHeightM = 0.5;
SE3 roverT_flu_cam();
bool isRover(ScenarioKind kind);
// The ground a rover drives on: fine soil (grain, small stones, nearly flat), or with `deck`
// a ship's deck (the same fine grain at a fraction of the contrast, no stones). `base` gives
// the seed, the thread count and the tile size (size_log2).
TerrainConfig roverTerrain(const TerrainConfig& base, bool deck);

class Scenario {
 public:
  // robot: which rover of kRoverTeam (0 or 1); ignored by the other scenarios.
  explicit Scenario(ScenarioKind kind) : Scenario(kind, defaultT_flu_cam(kind)) {}
  Scenario(ScenarioKind kind, SE3 T_flu_cam, int robot = 0);
  ScenarioKind kind() const { return kind_; }
  const SE3& T_flu_cam() const { return T_flu_cam_; }
  // Body pose at t_s seconds after the start. Smooth in t (C1 at least, C-infinity for all
  // but the survey's lane changes).
  SE3 T_w_b(double t_s) const;
  SE3 T_w_c(double t_s) const { return T_w_b(t_s) * T_flu_cam_; }
  // World-frame body velocity by a central difference of T_w_b (h = 1 ms).
  Eigen::Vector3d v_w(double t_s) const;

 private:
  ScenarioKind kind_;
  SE3 T_flu_cam_;
  int robot_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Whole sequences

struct ExposureStep {
  double t_s = 0.0;   // from this time on...
  double gain = 1.0;  // ...the brightness is the base times this (absolute, not cumulative)
};
// Parses "t:g,t:g,..." (seconds : factor); the error names the offending item.
Result<std::vector<ExposureStep>> parseExposureSteps(std::string_view text);

struct SequenceConfig {
  ScenarioKind scenario = ScenarioKind::kSurvey;
  std::uint64_t seed = 1;    // terrain and noise
  double duration_s = -1.0;  // < 0: defaultDurationS(scenario)
  double rate_hz = 70.0;
  std::int64_t t0_ns = 1'600'000'000'000'000'000;  // timestamp of frame 0
  double read_noise_dn = 0.0;                      // --noise: Gaussian sigma (DN); > 0 also enables shot noise
  double shot_dn_per_e = 0.05;                     // used only when read_noise_dn > 0
  bool motion_blur = false;
  double exposure_s = 0.004;  // exposure time spanned by the blur sub-frames
  int blur_samples = 5;
  int drop_every = 0;                        // > 0: every N-th frame (indices N-1, 2N-1, ...) is dropped
  std::vector<ExposureStep> exposure_steps;  // sorted by time
  bool write_depth = false;                  // mav0/depth0: 16-bit PNG, millimetres, 0 = no hit
  int png_compression = 1;
  int threads = 0;  // render threads; 0 = hardware concurrency
  CameraModel camera = defaultCamera();
  TerrainConfig terrain;  // terrain.seed is overwritten by seed; see effectiveTerrain()
  bool deck = false;      // rovers: the low-contrast deck instead of soil
  int robot = 0;          // kRoverTeam: the rover a camera backend renders (0 or 1)

  Status validate() const;
  double effectiveDurationS() const;
  // What is generated: scenarioTerrain(scenario, terrain) with its seed set to seed; a rover's
  // ground is roverTerrain()'s.
  TerrainConfig effectiveTerrain() const;
};

// One camera tick of the sequence, dropped or not.
struct FramePlan {
  std::int64_t index = 0;  // tick number from 0 (the device sequence)
  std::int64_t t_ns = 0;   // mid-exposure time
  double gain = 1.0;
  bool dropped = false;
};
// Every tick of the sequence in order. Pure; allocates the vector.
std::vector<FramePlan> planFrames(const SequenceConfig& config);
// Noise seed of one tick, shared by writeSequence and the camera backend.
std::uint64_t frameNoiseKey(std::uint64_t seed, std::int64_t index);
// Photometric parameters of one tick.
FrameParams frameParams(const SequenceConfig& config, const FramePlan& plan);
// Body poses of the blur sub-frames of a tick (1 pose without blur).
int subFramePoses(const SequenceConfig& config, const Scenario& scenario, std::int64_t t_ns, SE3* T_w_c_out,
                  int capacity);

struct SequenceStats {
  std::int64_t frames_written = 0;
  std::int64_t frames_dropped = 0;
  double terrain_s = 0.0;  // time spent generating the terrain
  double render_s = 0.0;   // wall time of rendering + writing
};

// Renders the sequence into an EuRoC/ASL folder at out_dir (created if missing):
// mav0/cam0/{data.csv,data/<t_ns>.png,sensor.yaml}, mav0/state_groundtruth_estimate0/
// (body pose at every tick, dropped ones included), optionally mav0/depth0/. kRoverTeam
// writes one such folder per rover, out_dir/rover0 and out_dir/rover1.
// What a sequence renders: its scenario (a rover's camera mount and robot); its terrain is
// config.effectiveTerrain().
Scenario sequenceScenario(const SequenceConfig& config);

Result<SequenceStats> writeSequence(const SequenceConfig& config, const std::string& out_dir);

// ---------------------------------------------------------------------------------------------
// Inline definitions: the renderer calls these per ray step, so they must inline.

namespace detail {
// floor() without the libm call the generic x86-64 ISA (no SSE4.1 roundsd) would make.
inline std::int64_t floorToInt(double v) {
  const auto i = static_cast<std::int64_t>(v);
  return static_cast<double>(i) > v ? i - 1 : i;
}
}  // namespace detail

inline double Terrain::heightAt(double x_m, double y_m) const {
  const double u = x_m * inv_hcell_, v = y_m * inv_hcell_;
  const std::int64_t iu = detail::floorToInt(u), iv = detail::floorToInt(v);
  const double fu = static_cast<double>(iu), fv = static_cast<double>(iv);
  const double ax = u - fu, ay = v - fv;
  const int x0 = static_cast<int>(iu & hmask_), x1 = static_cast<int>((iu + 1) & hmask_);
  const int y0 = static_cast<int>(iv & hmask_), y1 = static_cast<int>((iv + 1) & hmask_);
  const float* r0 = height_.data() + static_cast<std::size_t>(y0) * hsize_;
  const float* r1 = height_.data() + static_cast<std::size_t>(y1) * hsize_;
  const double h00 = static_cast<double>(r0[x0]), h10 = static_cast<double>(r0[x1]);
  const double h01 = static_cast<double>(r1[x0]), h11 = static_cast<double>(r1[x1]);
  const double h0 = h00 + ax * (h10 - h00);
  const double h1 = h01 + ax * (h11 - h01);
  return h0 + ay * (h1 - h0);
}

inline double Terrain::localSlopeBound(double x_m, double y_m) const {
  const auto tx = detail::floorToInt(x_m * inv_tile_m_) & tile_mask_;
  const auto ty = detail::floorToInt(y_m * inv_tile_m_) & tile_mask_;
  return static_cast<double>(
      tile_bound_[static_cast<std::size_t>(ty) * static_cast<std::size_t>(tiles_) + static_cast<std::size_t>(tx)]
          .slope);
}

inline void Terrain::localBounds(double x_m, double y_m, double* slope, double* ceiling) const {
  const auto tx = detail::floorToInt(x_m * inv_tile_m_) & tile_mask_;
  const auto ty = detail::floorToInt(y_m * inv_tile_m_) & tile_mask_;
  const detail::TileBound& b =
      tile_bound_[static_cast<std::size_t>(ty) * static_cast<std::size_t>(tiles_) + static_cast<std::size_t>(tx)];
  *slope = static_cast<double>(b.slope);
  *ceiling = static_cast<double>(b.ceiling);
}

inline float Terrain::bilinearMip(int level, double x_m, double y_m) const {
  const Mip& m = mips_[static_cast<std::size_t>(level)];
  const int mask = m.size - 1;
  // Level-l texel j covers level-0 texels [j 2^l, (j+1) 2^l), so its centre sits at
  // (j 2^l + (2^l - 1) / 2) texels.
  const double inv_scale = 1.0 / static_cast<double>(1 << level);  // exact: a power of two
  const double off = 0.5 - 0.5 * inv_scale;
  const double k = inv_texel_ * inv_scale;
  const double u = x_m * k - off, v = y_m * k - off;
  const std::int64_t iu = detail::floorToInt(u), iv = detail::floorToInt(v);
  const double fu = static_cast<double>(iu), fv = static_cast<double>(iv);
  const float ax = static_cast<float>(u - fu), ay = static_cast<float>(v - fv);
  const int x0 = static_cast<int>(iu & mask), x1 = static_cast<int>((iu + 1) & mask);
  const int y0 = static_cast<int>(iv & mask), y1 = static_cast<int>((iv + 1) & mask);
  const std::uint8_t* r0 = m.texels.data() + static_cast<std::size_t>(y0) * m.size;
  const std::uint8_t* r1 = m.texels.data() + static_cast<std::size_t>(y1) * m.size;
  const float a = static_cast<float>(r0[x0]) + ax * static_cast<float>(r0[x1] - r0[x0]);
  const float b = static_cast<float>(r1[x0]) + ax * static_cast<float>(r1[x1] - r1[x0]);
  return a + ay * (b - a);
}

inline float Terrain::radianceAt(double x_m, double y_m, float lod) const {
  const int last = static_cast<int>(mips_.size()) - 1;
  if (!(lod > 0.0f)) return bilinearMip(0, x_m, y_m);
  if (lod >= static_cast<float>(last)) return bilinearMip(last, x_m, y_m);
  const int l0 = static_cast<int>(lod);
  const float f = lod - static_cast<float>(l0);
  const float a = bilinearMip(l0, x_m, y_m);
  const float b = bilinearMip(l0 + 1, x_m, y_m);
  return a + f * (b - a);
}

}  // namespace flyvo::synth
