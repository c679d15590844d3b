#pragma once
// Two-view initialisation of the map (SVO's KLT initialiser, with ORB-SLAM's model
// selection). FAST corners of a reference frame are tracked with pyramidal KLT into later
// frames until their median disparity is large enough. Then a homography (planar ground seen
// by a downward camera) and an essential matrix are both fitted with RANSAC, the better one
// is chosen by the symmetric-transfer score ratio R_H = S_H / (S_H + S_E), its motion is
// recovered (the homography decomposition is disambiguated by cheirality), the inliers are
// triangulated and the result is checked: enough inliers, points in front of both cameras,
// and enough parallax. A camera standing still or only rotating never passes.
//
// The initialiser runs once per (re)initialisation, not in the steady state: it allocates
// (OpenCV images, KLT pyramids, correspondence vectors), bounded by max_corners and the image
// size, and a tracker may rebuild it when it has to re-initialise. Its KLT state (OpenCV
// images and point lists) stays behind a pointer, so OpenCV is no part of this interface.
//
// Conventions: T_cur_ref maps reference-camera points into the current camera. Pixels are
// raw (distorted) level-0 pixels; bearings are unit vectors from CameraModel::unproject.

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"

namespace flyvo::initializer {

enum class TwoViewModel { kNone, kHomography, kEssential };
const char* twoViewModelName(TwoViewModel model);

struct InitializerConfig {
  // Corners of the reference frame: cv::FAST, the strongest per grid cell, capped.
  int fast_threshold = 20;  // grey levels
  int cell_px = 25;         // grid cell edge, pixels
  int max_corners = 300;
  int border_px = 12;  // no corners closer than this to the image border
  // Pyramidal KLT from the reference frame to each new frame.
  int klt_window_px = 21;
  int klt_levels = 3;
  int klt_iterations = 30;
  double klt_forward_backward_px = 1.0;  // > 0: drop tracks whose backward track misses by more
  // When to try, and the tests the result must pass.
  int min_tracks = 50;                    // fewer: restart from the current frame
  double min_median_disparity_px = 40.0;  // median |px_cur - px_ref| before a model is fitted
  double ransac_threshold_px = 1.5;       // RANSAC inlier threshold, pixels
  double ransac_confidence = 0.999;
  int ransac_iterations = 2000;
  double homography_ratio = 0.45;  // R_H above this: homography (ORB-SLAM's value)
  // When the two physically valid homography motions explain the data equally well and no
  // off-plane match tells them apart, take the one whose plane faces the reference camera
  // (normal nearest the optical axis): right for a downward camera over the ground or a
  // camera facing a wall or board, wrong for a forward camera over a road (whose false
  // solution faces the camera) -- set false there to wait for a view that decides.
  bool prefer_facing_plane = true;
  int min_inliers = 40;         // triangulated points that pass every check
  double min_good_ratio = 0.8;  // good points / model inliers
  // Median triangulation angle of the good points. A forward-moving camera sees most points
  // near the focus of expansion, with little parallax: KITTI reaches 0.6 deg at 0.6 m.
  double min_median_parallax_deg = 0.5;
  // A failed fit at more than this multiple of min_median_disparity_px restarts from the
  // current frame, so a bad reference (or a pure rotation) cannot block forever.
  double restart_disparity_factor = 2.5;
  // Scale: > 0 makes the map metric, taking the distance of the reference camera to the
  // plane fitted to the points as this height (m). Otherwise the median depth of the points in
  // the reference frame is map_median_depth (the median: see mapScale in two_view.cpp).
  double height_above_ground_m = 0.0;
  double map_median_depth = 1.0;

  Status validate() const;
};

// One tracked corner, as given to the two-view solver.
struct Correspondence {
  Eigen::Vector2d px_ref = Eigen::Vector2d::Zero();
  Eigen::Vector2d px_cur = Eigen::Vector2d::Zero();
  Eigen::Vector3d f_ref = Eigen::Vector3d::UnitZ();  // unit bearing
  Eigen::Vector3d f_cur = Eigen::Vector3d::UnitZ();
};

struct InitPoint {
  Eigen::Vector2d px_ref = Eigen::Vector2d::Zero();
  Eigen::Vector2d px_cur = Eigen::Vector2d::Zero();
  Eigen::Vector3d f_ref = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d f_cur = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d p_ref = Eigen::Vector3d::Zero();  // triangulated, reference frame, map units
};

struct TwoViewResult {
  TwoViewModel model = TwoViewModel::kNone;
  SE3 T_cur_ref;
  std::vector<InitPoint> points;  // the good points only
  double score_ratio_h = 0.0;     // S_H / (S_H + S_E)
  int model_inliers = 0;          // RANSAC inliers of the chosen model
  double median_parallax_deg = 0.0;
  double scale = 1.0;                                           // map units per unit of the raw reconstruction
  Eigen::Vector3d plane_normal_ref = Eigen::Vector3d::UnitZ();  // of the chosen H (ref frame)
};

enum class InitState { kNoReference, kTracking, kInitialised };
const char* initStateName(InitState state);

// Why the last frame did not initialise.
enum class InitReason {
  kNone,
  kTooFewCorners,   // reference frame rejected
  kTooFewTracks,    // the tracks thinned out: restarted from this frame
  kSmallDisparity,  // keep tracking
  kModelFitFailed,  // RANSAC found no model
  kTooFewInliers,
  kLowParallax,
  kAmbiguous,  // two motions explain the homography equally well
  kBadImage,   // wrong size or empty
};
const char* initReasonName(InitReason reason);

// What the two-view solver saw, accepted or not (for logs and tuning).
struct TwoViewDiagnostics {
  InitReason reason = InitReason::kNone;
  TwoViewModel model = TwoViewModel::kNone;  // the model selection's choice
  double score_ratio_h = 0.0;
  int model_inliers = 0;
  int good_points = 0;         // of the chosen motion hypothesis
  int second_good_points = 0;  // of the runner-up hypothesis (ambiguity)
  // Homography ambiguity: off-plane matches explained by the best and the other motion.
  int off_plane_support = 0;
  int off_plane_support_second = 0;
  double median_parallax_deg = 0.0;
};

struct InitStep {
  InitState state = InitState::kNoReference;
  InitReason reason = InitReason::kNone;
  int n_tracks = 0;
  double median_disparity_px = 0.0;
  TwoViewDiagnostics two_view;  // set when the solver ran on this frame
};

class Initializer {
 public:
  static Result<Initializer> create(const InitializerConfig& config, const CameraModel& camera);
  ~Initializer();
  Initializer(Initializer&&) noexcept;
  Initializer& operator=(Initializer&&) noexcept;

  // Forget the reference; the next frame becomes it.
  void reset();

  // Feeds one frame (raw, camera-sized). The first frame (after create or reset) becomes
  // the reference; later frames are tracked against it. Once kInitialised, result() holds
  // the two-view reconstruction between referenceTimeNs() and currentTimeNs(), and further
  // frames are ignored until reset().
  InitStep addFrame(const ImageView8& image, std::int64_t t_ns);

  InitState state() const { return state_; }
  const TwoViewResult& result() const { return result_; }
  std::int64_t referenceTimeNs() const { return ref_t_ns_; }
  std::int64_t currentTimeNs() const { return cur_t_ns_; }
  const InitializerConfig& config() const { return config_; }

  // The geometric core on its own: model fit, selection, motion, triangulation and checks,
  // from matched bearings. focal_px converts pixel thresholds to the z = 1 plane. On a
  // refusal the status is kInvalid and diag->reason (if given) says which check failed.
  static Result<TwoViewResult> solveTwoView(std::span<const Correspondence> matches, const InitializerConfig& config,
                                            double focal_px, TwoViewDiagnostics* diag = nullptr);

 private:
  struct KltTracks;  // the reference image and the tracked corners (initializer.cpp)

  Initializer(const InitializerConfig& config, const CameraModel& camera);
  InitStep setReference(const ImageView8& image, std::int64_t t_ns);

  InitializerConfig config_;
  CameraModel camera_;
  InitState state_ = InitState::kNoReference;
  TwoViewResult result_;
  std::unique_ptr<KltTracks> klt_;
  std::int64_t ref_t_ns_ = 0;
  std::int64_t cur_t_ns_ = 0;
};

}  // namespace flyvo::initializer
