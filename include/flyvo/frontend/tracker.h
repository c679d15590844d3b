#pragma once
// The tracker: SVO's per-frame pipeline and its state machine.
//
//   kInitialising --(map bootstrapped)--> kTracking --(too few inliers)--> kLost
//   kLost --(re-initialised)--> kTracking
//
// A tracking frame runs: pyramid -> sparse image alignment against the previous frame ->
// reprojection + feature alignment against the keyframes -> motion-only pose refinement
// (outliers dropped) -> refinement of a bounded number of points -> keyframe decision
// (no keyframe of the window within keyframe_distance_ratio of the view: distance and turn).
//
// Map bootstrapping comes from a DepthSource (ground-truth depth on synthetic sequences) or
// from initialiseFromPoints() (the two-view initialiser's output). New points come from the
// DepthSource when there is one, else from the depth filter behind a mapping::MapperLink:
// every tracked frame goes to the mapper as a job (pyramid copy and pose), a new keyframe's
// job carries the corners of its free cells to seed, and converged seeds come back as points
// of their reference keyframe, inserted by the tracker (the map's only writer) at the start
// of the next tracked frame. The tracker only borrows the link: whoever composes the run
// builds it (odometry::Odometry an inline SyncMapperLink, deterministic; the pipeline a
// ThreadedMapperLink), so a run holds exactly the depth filter its composer made.
//
// Cameras with distortion (radtan, equidistant, FOV) are handled in one of two ways.
// TrackerConfig::resample_to_pinhole resamples each frame once to a pinhole image of the same
// intrinsics (vision::Undistorter, maps precomputed in configure), and trackingCamera() is
// that pinhole camera. Without it (the default) the tracker works on the raw image, as
// rpg_svo does: the pyramid and the corners are the camera's own, and every projection,
// Jacobian and affine warp goes through the lens model (vision::CameraF, in float, in sparse
// alignment and the reprojector; CameraModel elsewhere), and trackingCamera() is the
// configured camera. Pinhole cameras keep the closed forms either way. Pixels in map
// observations are pixels of trackingCamera().
//
// Single thread and deterministic: the same frames give the same output bit for bit (no
// clocks or randomness influence results; stage times are measured but only reported).
// configure() sizes everything; processFrame() allocates nothing.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/frontend/depth_source.h"
#include "flyvo/frontend/planar.h"
#include "flyvo/frontend/pose_optimizer.h"
#include "flyvo/frontend/reprojector.h"
#include "flyvo/frontend/sparse_image_align.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/trajectory.h"
#include "flyvo/map/map.h"
#include "flyvo/mapping/depth_filter.h"
#include "flyvo/mapping/mapper.h"
#include "flyvo/vision/fast.h"
#include "flyvo/vision/pyramid.h"
#include "flyvo/vision/undistort.h"

namespace flyvo::frontend {

enum class TrackingState { kInitialising, kTracking, kLost };
const char* trackingStateName(TrackingState state);

struct TrackerConfig {
  int pyramid_levels = 5;
  SparseAlignConfig align;
  ReprojectorConfig reproject;
  PoseRefineConfig pose;
  vision::FastGridConfig detector;  // width/height are taken from the camera
  map::MapConfig map;               // width/height/levels are taken from the camera and pyramid
  int max_refined_points = 20;      // points refined per frame (structure-only BA)
  int refine_iterations = 5;
  int min_inliers = 30;      // fewer after pose refinement: the frame is lost
  int min_init_points = 50;  // a bootstrap with fewer points is refused
  // A new keyframe when no keyframe of the window sees about this view: for every keyframe,
  // (its distance + keyframe_rotation_weight x the angle between its optical axis and the
  // current one x d) > keyframe_distance_ratio x d, d the keyframe_depth_quantile of the
  // tracked depths. Distance alone placed no keyframe while a car turned: the view turned
  // over before seeds from the new view existed, and only keyframes spaced densely enough
  // everywhere else (costing accuracy on every other sequence) happened to have some. The low
  // depth quantile spaces keyframes by the near scene, whose view changes first under forward
  // motion; over flat ground it is close to the median.
  double keyframe_distance_ratio = 0.12;
  double keyframe_depth_quantile = 0.2;
  double keyframe_rotation_weight = 1.0;
  // Start sparse alignment from the last frame-to-frame motion instead of zero motion.
  bool constant_velocity_prior = true;
  // Without a DepthSource: seed new keyframes into the depth filter. Read by whoever composes
  // the run (Odometry, the pipeline), which builds the mapper link only with this on.
  bool use_depth_filter = true;
  mapping::DepthFilterConfig depth_filter;
  // A new keyframe's seeds search inverse depths out to 1 / (this x the nearest tracked point's
  // depth), at least 1 / (0.1 x median). SVO takes the nearest point itself: then a camera
  // driving or turning towards structure nearer than any it tracks (a hedge at a street
  // corner) never finds those depths, and the map dies with the view.
  double seed_min_depth_ratio = 0.25;
  int max_converged_per_frame = 100;  // converged seeds turned into points per frame, at most
  // Resample every frame of a distorted camera to a pinhole image first (5.3 M instructions a
  // 752x480 frame); off (the default): track on the raw image through the lens model (4.5 M
  // fewer a frame on the survey, as accurate). Off by default since the relocaliser aligns its
  // matches photometrically: its ORB corners alone (~1 px) made raw-image relocalisation less
  // accurate than resampled (KidnapOdometry 1.7 cm after one kidnap, the revisit flight 17 of
  // 20). No effect on a pinhole camera.
  bool resample_to_pinhole = false;
  // Track on the raw image's whole field, the lens's rim included. Off: features and map
  // points stay within the field a pinhole image of the same intrinsics covers (the field the
  // resampled path saw). On UZH VAMR the rim's points raise the ATE from 1.2 to 2.4 mm (its
  // two-coefficient radial calibration extrapolates there); on the survey it is no better.
  bool use_lens_rim = false;
  // kPlanar: a ground robot over flat ground (flyvo/frontend/planar.h): the map starts on the
  // first frame from the ground plane, poses keep to the plane, keyframes follow ground overlap.
  MotionModel motion_model = MotionModel::kSixDof;
  PlanarConfig planar;

  // The camera of the images the front end will work on for the configured camera `cam`:
  // `cam`, or its pinhole version with resample_to_pinhole (Tracker::trackingCamera()).
  CameraModel trackingCamera(const CameraModel& cam) const;
  // The map of keyframes and points the tracker keeps for frames of `cam`.
  map::MapConfig mapConfig(const CameraModel& cam) const;
  // The mapper this tracker feeds (frame size, levels, seed capacity filled in), for the
  // tracking camera `cam`.
  mapping::MapperConfig mapperConfig(const CameraModel& cam) const;

  Status validate() const;
};

struct StageTimesNs {
  std::int64_t pyramid = 0;
  std::int64_t sparse_align = 0;
  std::int64_t reproject = 0;  // includes feature alignment
  std::int64_t pose = 0;
  std::int64_t structure = 0;
  std::int64_t keyframe = 0;  // new keyframe: corners, points
  std::int64_t total = 0;
};

struct FrameResult {
  std::uint64_t frame_id = 0;
  std::int64_t t_ns = 0;
  TrackingState state = TrackingState::kInitialising;
  bool pose_valid = false;
  SE3 T_w_c;
  bool is_keyframe = false;
  int n_matches = 0;
  int n_inliers = 0;
  int n_outliers = 0;
  float quality = 0.0f;  // inliers / max_features, in [0, 1]
  SparseAlignStats align;
  ReprojectStats reproject;
  StageTimesNs times;
};

class Tracker {
 public:
  Status configure(const TrackerConfig& config, const CameraModel& cam);
  // Bytes configure() allocates for the frames' images: the pyramids of the current, the
  // last and a relocalisation request's frame, and the resampled frame when resampling.
  static std::size_t imageBytes(const TrackerConfig& config, const CameraModel& cam);
  const TrackerConfig& config() const { return config_; }
  // The camera of the images the front end works on: the configured one, or its pinhole
  // version with resample_to_pinhole.
  const CameraModel& trackingCamera() const { return cam_; }

  // Borrowed until replaced or the tracker is destroyed. nullptr: no depth source (the
  // planar model's ground plane when motion_model is planar).
  void setDepthSource(const DepthSource* source) { depth_source_ = source; }
  const DepthSource* depthSource() const { return depth(); }
  // The depth filter's link, built from config().mapperConfig(trackingCamera()) for
  // trackingCamera(). Borrowed until replaced, configure() or the tracker's destruction; set
  // it after configure() and before the first frame. nullptr (configure()'s default): no depth
  // filter, new points come only from a DepthSource.
  void setMapperLink(mapping::MapperLink* link) { mapper_ = link; }
  const mapping::MapperLink* mapperLink() const { return mapper_; }
  // The relocaliser the current mapper consults (borrowed; after setMapperLink). False
  // without a mapper (use_depth_filter off).
  bool setRelocaliser(mapping::RelocaliserPort* reloc);
  // The world frame's number (raised by the owner on re-initialisation): the mapper drops
  // the relocaliser's keyframes of older worlds.
  void setWorld(std::uint32_t world) { world_ = world; }

  // Lost: hands this frame to the relocaliser on the mapper (one request at a time). False
  // when there is no relocaliser, no free mapper slot or a request is already pending.
  bool requestRelocalisation(const ImageView8& img, std::int64_t t_ns);
  bool relocalisationPending() const { return reloc_pending_; }
  enum class RelocOutcome { kNone, kPending, kFailed, kResumed };
  // Collects the answer. kResumed: the map was rebuilt in the same world around the
  // recovered pose of the request frame (its inlier points), and the tracker is tracking;
  // relocalisedPose() is that frame's pose.
  RelocOutcome pollRelocalisation();
  const StampedPose& relocalisedPose() const { return reloc_pose_; }

  // Bootstraps the map from one frame whose pose is known: corners of `img`, depths from
  // `depth`. Moves to kTracking.
  Status initialiseFromDepth(const ImageView8& img, std::int64_t t_ns, const SE3& T_w_c, const DepthSource& depth);
  // Bootstraps from given pixels of `img` (in the configured camera's image) and their world points (e.g. the two-view
  // initialiser's triangulation). Moves to kTracking.
  Status initialiseFromPoints(const ImageView8& img, std::int64_t t_ns, const SE3& T_w_c,
                              std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w);

  // One camera frame (camera-sized, grey). Initialising or lost: bootstraps from the depth
  // source when there is one, else reports pose_valid = false.
  FrameResult processFrame(const ImageView8& img, std::int64_t t_ns);

  TrackingState state() const { return state_; }
  const map::Map& map() const { return map_; }
  void reset();

  // Map points that came from the depth filter since configure().
  int convergedPoints() const { return converged_points_; }
  int activeSeeds() const { return mapper_ != nullptr ? mapper_->activeSeeds() : 0; }
  // Frames the mapper had no free slot for, and keyframes among them (seeds not started).
  std::uint64_t mapperJobsDropped() const { return mapper_jobs_dropped_; }
  std::uint64_t keyframesUnseeded() const { return keyframes_unseeded_; }

 private:
  // The depth source in use: the one set, else the planar model's ground.
  const DepthSource* depth() const {
    return depth_source_ != nullptr ? depth_source_ : (planar_.active() ? &planar_ : nullptr);
  }
  // A tracking frame's stages, in the order track() runs them.
  void track(FrameResult* result);
  void alignToLastFrame(FrameResult* result);
  std::size_t reprojectMap(FrameResult* result);  // returns the matches in matches_
  // False: too few inliers (lost). True: the inliers lead matches_, *n_inliers of them.
  bool refinePose(std::size_t n_matches, FrameResult* result, std::size_t* n_inliers);
  void refineStructure(std::size_t n_inliers);
  // The inliers become the next frame's reference; their depths give the scene depth.
  void keepInliers(std::size_t n_inliers);
  bool needKeyframe() const;
  void addKeyframe(FrameResult* result);
  // The frame (pyramids_[cur_]) to the depth filter; a keyframe's job carries its seeds.
  void submitToMapper(bool is_keyframe, std::uint64_t frame_id);

  // Initialising or lost with a depth source: bootstraps from it; false if it refused.
  bool reinitialiseFromDepth(const ImageView8& img, std::int64_t t_ns, FrameResult* result);
  // A new map of one keyframe (pyramids_[cur_]) from boot_px_/boot_pw_/boot_level_[0, n);
  // advances cur_ on success.
  Status bootstrap(std::uint64_t frame_id, std::int64_t t_ns, const SE3& T_w_c, std::size_t n, int min_points);
  int seedNewPoints(map::KeyframeSlot kf, std::int64_t t_ns, const SE3& T_w_c);
  void startSeeds(mapping::MapperJob* job);
  void describeKeyframe(mapping::MapperJob* job);
  int insertConverged();
  // Motion-only refinement of T_c_w against matches_[0, n); inlier_ marks the inliers.
  PoseRefineStats optimizeAgainstMatches(std::size_t n, SE3* T_c_w);
  // Relocalisation: the request frame (pyramids_[cur_]) against the map held, from a pose guess.
  bool refineAgainstMap(const SE3& T_c_w_guess);
  // The frame as the front end sees it: img itself, or its pinhole resampling.
  ImageView8 toPinhole(const ImageView8& img);
  bool depthAtPinhole(const DepthSource& depth, std::int64_t t_ns, const Eigen::Vector2f& px, double* d) const;
  // The point at z = depth seen at pixel px of cam_.
  bool backProject(const Eigen::Vector2f& px, double depth, Eigen::Vector3d* p_c) const;
  // Pixel px of cam_ lies in the field the tracker uses (see TrackerConfig::use_lens_rim).
  bool inTrackedField(const Eigen::Vector2f& px) const;
  // The id of the frame counted `n` (frame_counter_ counts from 1).
  static FrameId frameId(std::uint64_t n) { return FrameId(static_cast<std::int64_t>(n)); }

  TrackerConfig config_;
  CameraModel cam_;                  // trackingCamera()
  bool pinhole_field_only_ = false;  // distorted cam_ without use_lens_rim
  vision::Undistorter undistort_;
  Image8 undistorted_;  // camera-sized when undistort_ is active (resample_to_pinhole)
  const DepthSource* depth_source_ = nullptr;
  PlanarGround planar_;
  TrackingState state_ = TrackingState::kInitialising;
  std::uint64_t frame_counter_ = 0;
  std::int64_t t_ns_ = 0;

  vision::ImagePyramid pyramids_[2];
  int cur_ = 0;     // index of the current frame's pyramid; 1 - cur_ is the previous frame
  SE3 T_c_w_;       // current
  SE3 T_last_w_;    // previous frame
  SE3 T_cur_last_;  // last frame-to-frame motion (velocity prior)
  bool have_last_ = false;

  map::Map map_;
  SparseImageAlign aligner_;
  Reprojector reprojector_;
  vision::FastGridDetector detector_;

  std::vector<FeatureMatch> last_matches_;  // inliers of the previous frame
  int n_last_ = 0;
  std::vector<FeatureMatch> matches_;
  std::vector<Eigen::Vector3f> p_ref_;
  std::vector<PoseObservation> pose_obs_;
  std::vector<std::uint8_t> inlier_;
  std::vector<double> depth_scratch_;  // inlier depths, for the median scene depth
  std::vector<vision::Corner> corners_;
  std::vector<PointObservation> point_obs_;
  // Depth filter (monocular path), behind the mapper link.
  mapping::MapperLink* mapper_ = nullptr;  // borrowed (setMapperLink)
  std::vector<mapping::ConvergedMsg> converged_;
  FrameId map_first_frame_id_{0};  // the current map's first keyframe (a new world after reset)
  double last_median_depth_ = 0.0;
  double last_kf_depth_ = 0.0;  // keyframe_depth_quantile of the tracked depths
  double last_min_depth_ = 0.0;
  int converged_points_ = 0;  // since configure, for tests and logs
  std::uint32_t world_ = 0;
  bool reloc_pending_ = false;
  bool have_relocaliser_ = false;
  vision::ImagePyramid reloc_pyr_;  // the frame of the pending request
  std::uint64_t reloc_frame_id_ = 0;
  std::int64_t reloc_t_ns_ = 0;
  StampedPose reloc_pose_;
  std::unique_ptr<mapping::RelocMsg> reloc_msg_;
  std::uint64_t mapper_jobs_dropped_ = 0;
  std::uint64_t keyframes_unseeded_ = 0;
  // Bootstrap scratch.
  std::vector<Eigen::Vector2f> boot_px_;
  std::vector<Eigen::Vector3d> boot_pw_;
  std::vector<int> boot_level_;
};

}  // namespace flyvo::frontend
