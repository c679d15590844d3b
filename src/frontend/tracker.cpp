#include "flyvo/frontend/tracker.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <type_traits>
#include <utility>

#include "flyvo/core/clock.h"
#include "flyvo/frontend/tracker_params.h"
#include "flyvo/vision/camera_f.h"

namespace flyvo::frontend {
namespace {

// Stage times of one frame: each lap() is the time since the previous one (or construction).
class StageTimer {
 public:
  std::int64_t lap() {
    const std::int64_t t = nowNs();
    const std::int64_t d = t - last_;
    last_ = t;
    return d;
  }

 private:
  std::int64_t last_ = nowNs();
};

// Median and minimum of depths[0, n), reordering them; both 0 when n == 0.
void medianAndMinDepth(std::vector<double>& depths, std::size_t n, double* median, double* min) {
  *median = 0.0;
  *min = 0.0;
  if (n == 0) return;
  const auto first = depths.begin();
  const auto mid = first + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(first, mid, first + static_cast<std::ptrdiff_t>(n));
  *median = *mid;
  *min = *std::min_element(first, mid + 1);
}

}  // namespace

const char* trackingStateName(TrackingState state) {
  // In the order of the enumerators.
  static constexpr std::array<const char*, 3> kNames = {"initialising", "tracking", "lost"};
  static_assert(static_cast<std::size_t>(TrackingState::kLost) + 1 == kNames.size());
  const auto i = static_cast<std::size_t>(state);
  return i < kNames.size() ? kNames[i] : "?";
}

Status TrackerConfig::validate() const { return config::check(*this, "TrackerConfig."); }

CameraModel TrackerConfig::trackingCamera(const CameraModel& cam) const {
  if (!resample_to_pinhole || cam.distortion == DistortionModel::kNone) return cam;
  CameraModel pinhole = cam;
  pinhole.distortion = DistortionModel::kNone;
  pinhole.d = {};
  return pinhole;
}

mapping::MapperConfig TrackerConfig::mapperConfig(const CameraModel& cam) const {
  mapping::MapperConfig mc;
  mc.depth_filter = depth_filter;
  mc.max_seeds_per_keyframe = std::max(1, detector.max_corners);
  mc.max_converged_per_job = std::max(1, max_converged_per_frame);
  mc.width = cam.width;
  mc.height = cam.height;
  mc.pyramid_levels = pyramid_levels;
  mc.max_keyframes = map.max_keyframes;
  return mc;
}

map::MapConfig TrackerConfig::mapConfig(const CameraModel& cam) const {
  map::MapConfig mc = map;
  mc.width = cam.width;
  mc.height = cam.height;
  mc.pyramid_levels = pyramid_levels;
  return mc;
}

std::size_t Tracker::imageBytes(const TrackerConfig& config, const CameraModel& cam) {
  const std::size_t pyramid = vision::ImagePyramid::bytes(cam.width, cam.height, config.pyramid_levels);
  const std::size_t resampled = config.resample_to_pinhole && cam.distortion != DistortionModel::kNone
                                    ? static_cast<std::size_t>(cam.width) * static_cast<std::size_t>(cam.height)
                                    : 0;
  return (std::extent_v<decltype(pyramids_)> + 1) * pyramid + resampled;
}

Status Tracker::configure(const TrackerConfig& config, const CameraModel& cam) {
  if (Status s = config.validate(); !s) return s;
  if (cam.width <= 0 || cam.height <= 0 || !(cam.fx > 0.0) || !(cam.fy > 0.0)) {
    return {Errc::kInvalid, "Tracker: camera size and focal lengths must be positive"};
  }
  // Tracking on the raw image, the undistorter is configured with the lens removed, which
  // makes it a pass-through.
  CameraModel lens_removed = cam;
  lens_removed.distortion = DistortionModel::kNone;
  lens_removed.d = {};
  if (Status s = undistort_.configure(config.resample_to_pinhole ? cam : lens_removed); !s) return s;
  config_ = config;
  cam_ = config.trackingCamera(cam);
  undistorted_ = undistort_.active() ? Image8(cam.width, cam.height) : Image8();
  for (auto& p : pyramids_) {
    if (Status s = p.configure(cam.width, cam.height, config.pyramid_levels); !s) return s;
  }
  const map::MapConfig mc = config.mapConfig(cam);
  if (Status s = map_.configure(mc); !s) return s;
  const int n_track = std::max(config.reproject.max_features, config.detector.max_corners);
  SparseAlignConfig ac = config.align;
  ac.max_points = std::max(ac.max_points, n_track);
  if (Status s = aligner_.configure(ac, cam_); !s) return s;
  if (Status s = reprojector_.configure(config.reproject, cam_, mc.max_points); !s) return s;
  pinhole_field_only_ = cam_.distortion != DistortionModel::kNone && !config.use_lens_rim;
  reprojector_.setPinholeFieldOnly(pinhole_field_only_);
  vision::FastGridConfig dc = config.detector;
  dc.width = cam.width;
  dc.height = cam.height;
  if (Status s = detector_.configure(dc); !s) return s;
  if (Status s = planar_.configure(config.planar, config.motion_model == MotionModel::kPlanar, cam); !s) return s;

  const auto nt = static_cast<std::size_t>(n_track);
  const auto nf = static_cast<std::size_t>(config.reproject.max_features);
  last_matches_.resize(nt);
  matches_.resize(nf);
  p_ref_.resize(nt);
  pose_obs_.resize(nf);
  inlier_.resize(nf);
  depth_scratch_.resize(nt);
  corners_.resize(static_cast<std::size_t>(dc.max_corners));
  point_obs_.resize(map::kMaxObservations + 1);
  boot_px_.resize(static_cast<std::size_t>(dc.max_corners));
  boot_pw_.resize(static_cast<std::size_t>(dc.max_corners));
  boot_level_.resize(static_cast<std::size_t>(dc.max_corners));
  mapper_ = nullptr;
  converged_.resize(static_cast<std::size_t>(std::max(1, config.max_converged_per_frame)));
  mapper_jobs_dropped_ = 0;
  keyframes_unseeded_ = 0;
  if (Status s = reloc_pyr_.configure(cam.width, cam.height, config.pyramid_levels); !s) return s;
  reloc_msg_ = std::make_unique<mapping::RelocMsg>();
  reloc_pending_ = false;
  have_relocaliser_ = false;
  converged_points_ = 0;
  reset();
  return Status::ok();
}

void Tracker::reset() {
  map_.clear();
  // Seeds of the old map would converge into the new one at the wrong scale: every later
  // mapper job says the world starts after this frame.
  map_first_frame_id_ = frameId(frame_counter_ + 1);
  reloc_frame_id_ = 0;  // an answer still in flight belongs to the old map: it will not match
  state_ = TrackingState::kInitialising;
  n_last_ = 0;
  have_last_ = false;
  T_c_w_ = SE3();
  T_last_w_ = SE3();
  T_cur_last_ = SE3();
}

// ------------------------------------------------------------------ the state machine

FrameResult Tracker::processFrame(const ImageView8& img, std::int64_t t_ns) {
  FrameResult result;
  const std::int64_t t_start = nowNs();
  result.frame_id = ++frame_counter_;
  result.t_ns = t_ns;
  t_ns_ = t_ns;
  if (!pyramids_[cur_].build(toPinhole(img))) {
    result.state = state_;
    return result;
  }
  result.times.pyramid = nowNs() - t_start;
  if (state_ == TrackingState::kTracking) {
    track(&result);
  } else if (depth() != nullptr && reinitialiseFromDepth(img, t_ns, &result)) {
    result.times.total = nowNs() - t_start;
    return result;  // initialiseFromDepth already advanced to the next buffer
  }
  result.state = state_;
  result.T_w_c = T_c_w_.inverse();
  if (result.pose_valid) T_last_w_ = T_c_w_;
  cur_ = 1 - cur_;
  result.times.total = nowNs() - t_start;
  return result;
}

void Tracker::track(FrameResult* result) {
  StageTimer timer;
  insertConverged();
  alignToLastFrame(result);
  result->times.sparse_align = timer.lap();
  const std::size_t n_matches = reprojectMap(result);
  result->times.reproject = timer.lap();
  std::size_t n_inliers = 0;
  const bool tracked = refinePose(n_matches, result, &n_inliers);
  result->times.pose = timer.lap();
  if (!tracked) {
    state_ = TrackingState::kLost;
    result->pose_valid = false;
    return;
  }
  refineStructure(n_inliers);
  result->times.structure = timer.lap();
  keepInliers(n_inliers);
  if (needKeyframe()) addKeyframe(result);
  submitToMapper(result->is_keyframe, frame_counter_);
  result->times.keyframe = timer.lap();
  result->pose_valid = true;
}

bool Tracker::reinitialiseFromDepth(const ImageView8& img, std::int64_t t_ns, FrameResult* result) {
  // (Re-)initialise where the camera was last believed to be, so the trajectory continues.
  const SE3 T_w_c = have_last_ ? T_c_w_.inverse() : (planar_.active() ? planar_.T_w_c0() : SE3());
  --frame_counter_;  // initialiseFromDepth counts the frame itself
  if (!initialiseFromDepth(img, t_ns, T_w_c, *depth())) return false;
  result->pose_valid = true;
  result->is_keyframe = true;
  result->state = state_;
  result->T_w_c = T_w_c;
  return true;
}

// ------------------------------------------------------------------ the tracking stages

void Tracker::alignToLastFrame(FrameResult* result) {
  std::size_t n_ref = 0;
  for (int i = 0; i < n_last_; ++i) {
    const FeatureMatch& m = last_matches_[static_cast<std::size_t>(i)];
    if (!map_.isPoint(m.point)) continue;
    p_ref_[n_ref++] = (T_last_w_ * map_.point(m.point).p_w).cast<float>();
  }
  SE3 T_cur_last = config_.constant_velocity_prior ? T_cur_last_ : SE3();
  result->align = aligner_.align(pyramids_[1 - cur_], pyramids_[cur_],
                                 std::span<const Eigen::Vector3f>(p_ref_.data(), n_ref), &T_cur_last);
  T_c_w_ = T_cur_last * T_last_w_;
}

std::size_t Tracker::reprojectMap(FrameResult* result) {
  const ReprojectStats rs = reprojector_.reproject(map_, pyramids_[cur_], T_c_w_, frame_counter_, matches_);
  result->n_matches = rs.matches;
  result->reproject = rs;
  return static_cast<std::size_t>(rs.matches);
}

PoseRefineStats Tracker::optimizeAgainstMatches(std::size_t nm, SE3* T_c_w) {
  for (std::size_t i = 0; i < nm; ++i) {
    const FeatureMatch& m = matches_[i];
    pose_obs_[i] = PoseObservation{map_.point(m.point).p_w, m.px.cast<double>(), m.level};
  }
  return optimizePose(cam_, std::span<const PoseObservation>(pose_obs_.data(), nm),
                      std::span<std::uint8_t>(inlier_.data(), nm), config_.pose, T_c_w,
                      planar_.active() && config_.planar.prior_weight > 0.0 ? &planar_ : nullptr);
}

bool Tracker::refinePose(std::size_t nm, FrameResult* result, std::size_t* n_inliers) {
  SE3 T_c_w = T_c_w_;
  const PoseRefineStats ps = optimizeAgainstMatches(nm, &T_c_w);
  result->n_inliers = ps.inliers;
  result->n_outliers = ps.outliers;
  result->quality = std::min(1.0f, static_cast<float>(ps.inliers) / static_cast<float>(config_.reproject.max_features));
  if (ps.inliers < config_.min_inliers) return false;
  T_c_w_ = T_c_w;
  std::size_t n_in = 0;
  for (std::size_t i = 0; i < nm; ++i) {
    if (inlier_[i]) matches_[n_in++] = matches_[i];
  }
  *n_inliers = n_in;
  return true;
}

void Tracker::refineStructure(std::size_t n_in) {
  // A rotating window over the inliers, so every point is refined now and then.
  const std::size_t n_refine = std::min(n_in, static_cast<std::size_t>(config_.max_refined_points));
  const std::size_t offset = n_in > 0 ? static_cast<std::size_t>(frame_counter_ * n_refine % n_in) : 0;
  for (std::size_t j = 0; j < n_refine; ++j) {
    const FeatureMatch& m = matches_[(offset + j) % n_in];
    map::MapPoint& p = map_.point(m.point);
    std::size_t k = 0;
    for (int o = 0; o < p.n_obs; ++o) {
      const map::Observation& ob = p.obs[static_cast<std::size_t>(o)];
      if (!map_.isKeyframe(ob.keyframe)) continue;
      point_obs_[k++] = PointObservation{map_.keyframe(ob.keyframe).T_w_c.inverse(), ob.px.cast<double>()};
    }
    // Keyframe observations only, as SVO does. Adding the current frame's would pull the point
    // onto a pose that was itself just fitted to it: over the short baselines between
    // keyframes, points and poses then drift together (on a 7 m survey the translation came
    // out 4x too short, with the motion absorbed into rotation).
    if (k >= 2) {
      Eigen::Vector3d p_w = p.p_w;
      if (refinePoint(cam_, std::span<const PointObservation>(point_obs_.data(), k), config_.refine_iterations, &p_w)) {
        p.p_w = p_w;
      }
    }
    p.last_refined_frame = frame_counter_;
  }
}

void Tracker::keepInliers(std::size_t n_in) {
  T_cur_last_ = T_c_w_ * T_last_w_.inverse();
  n_last_ = 0;
  for (std::size_t i = 0; i < n_in; ++i) {
    last_matches_[static_cast<std::size_t>(n_last_++)] = matches_[i];
    depth_scratch_[i] = (T_c_w_ * map_.point(matches_[i].point).p_w).z();
  }
  // The scene depth is the median (as in SVO), not the mean: a forward-moving camera keeps
  // points near the focus of expansion at many times the typical depth, and their mean
  // spaced the keyframes so far apart that the map ran out before the next one.
  medianAndMinDepth(depth_scratch_, n_in, &last_median_depth_, &last_min_depth_);
  last_kf_depth_ = last_median_depth_;
  if (n_in > 0 && config_.keyframe_depth_quantile < 0.5) {
    // medianAndMinDepth left the depths below the median in front of it.
    const auto q = depth_scratch_.begin() +
                   static_cast<std::ptrdiff_t>(config_.keyframe_depth_quantile * static_cast<double>(n_in - 1) + 0.5);
    std::nth_element(depth_scratch_.begin(), q, depth_scratch_.begin() + static_cast<std::ptrdiff_t>(n_in / 2));
    last_kf_depth_ = *q;
  }
}

bool Tracker::needKeyframe() const {
  const SE3 T_w_c = T_c_w_.inverse();
  const Eigen::Vector3d center = T_w_c.translation();
  if (planar_.active()) {
    const map::KeyframeSlot nearest = map_.nearestKeyframe(center);
    return !nearest.valid() ||
           planar_.groundOverlap(map_.keyframe(nearest).T_w_c, T_c_w_) < config_.planar.keyframe_overlap;
  }
  const Eigen::Vector3d axis = T_w_c.rotationMatrix().col(2);
  const double limit = config_.keyframe_distance_ratio * last_kf_depth_;
  for (int k = 0; k < map_.maxKeyframes(); ++k) {
    const map::KeyframeSlot slot(k);
    if (!map_.isKeyframe(slot)) continue;
    const map::Keyframe& kf = map_.keyframe(slot);
    double change = (kf.center() - center).norm();
    if (config_.keyframe_rotation_weight > 0.0) {
      const double c = std::clamp(kf.T_w_c.rotationMatrix().col(2).dot(axis), -1.0, 1.0);
      change += config_.keyframe_rotation_weight * std::acos(c) * last_kf_depth_;
    }
    if (change <= limit) return false;
  }
  return true;
}

void Tracker::addKeyframe(FrameResult* result) {
  const SE3 T_w_c = T_c_w_.inverse();
  const map::KeyframeSlot kf = map_.addKeyframe(frameId(frame_counter_), t_ns_, T_w_c, pyramids_[cur_]);
  if (!kf.valid()) return;
  detector_.resetOccupancy();
  int k = 0;
  for (int i = 0; i < n_last_; ++i) {
    const FeatureMatch& m = last_matches_[static_cast<std::size_t>(i)];
    if (!map_.isPoint(m.point)) continue;  // freed with the keyframe that was dropped
    map_.addObservation(m.point, kf, m.px, m.level);
    detector_.setOccupied(m.px.x(), m.px.y());
    last_matches_[static_cast<std::size_t>(k++)] = m;
  }
  n_last_ = k;
  if (depth() != nullptr) seedNewPoints(kf, t_ns_, T_w_c);
  result->is_keyframe = true;
}

// ------------------------------------------------------------------ bootstrapping

ImageView8 Tracker::toPinhole(const ImageView8& img) {
  if (!undistort_.active() || img.width != cam_.width || img.height != cam_.height || img.data == nullptr) return img;
  undistort_.apply(img, undistorted_.view());
  return std::as_const(undistorted_).view();
}

bool Tracker::depthAtPinhole(const DepthSource& depth, std::int64_t t_ns, const Eigen::Vector2f& px, double* d) const {
  Eigen::Vector2f src;
  if (!undistort_.distortedPixel(px, &src)) return false;
  return depth.depthAt(t_ns, src, d) && *d > 0.0;
}

bool Tracker::inTrackedField(const Eigen::Vector2f& px) const {
  if (!pinhole_field_only_) return true;
  Eigen::Vector3d f;
  return cam_.unproject(px.cast<double>(), &f) &&
         vision::inPinholeField(cam_, f, static_cast<double>(config_.reproject.border_px));
}

bool Tracker::backProject(const Eigen::Vector2f& px, double depth, Eigen::Vector3d* p_c) const {
  if (cam_.distortion == DistortionModel::kNone) {
    *p_c = Eigen::Vector3d((double{px.x()} - cam_.cx) / cam_.fx * depth, (double{px.y()} - cam_.cy) / cam_.fy * depth,
                           depth);
    return true;
  }
  Eigen::Vector3d f;
  if (!cam_.unproject(px.cast<double>(), &f) || !(f.z() > 1e-9)) return false;
  *p_c = f * (depth / f.z());
  return true;
}

Status Tracker::bootstrap(std::uint64_t frame_id, std::int64_t t_ns, const SE3& T_w_c, std::size_t n, int min_points) {
  if (static_cast<int>(n) < min_points) {
    return {Errc::kInvalid,
            "Tracker bootstrap: " + std::to_string(n) + " points, need at least " + std::to_string(min_points)};
  }
  map_.clear();
  map_first_frame_id_ = frameId(frame_id);
  const map::KeyframeSlot kf = map_.addKeyframe(frameId(frame_id), t_ns, T_w_c, pyramids_[cur_]);
  if (!kf.valid()) return {Errc::kFull, "Tracker bootstrap: no keyframe slot"};
  n_last_ = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const map::PointId id = map_.addPoint(boot_pw_[i], kf, boot_px_[i], boot_level_[i]);
    if (id == map::kInvalidId) break;
    if (n_last_ < static_cast<int>(last_matches_.size())) {
      last_matches_[static_cast<std::size_t>(n_last_++)] = FeatureMatch{id, boot_px_[i], boot_level_[i]};
    }
  }
  T_c_w_ = T_w_c.inverse();
  T_last_w_ = T_c_w_;
  T_cur_last_ = SE3();
  have_last_ = true;
  state_ = TrackingState::kTracking;
  if (depth() == nullptr) {
    // The bootstrap keyframe seeds the depth filter too (SVO adds the initialiser's second
    // frame to it): without this the first new points wait for the second keyframe, and a
    // forward-moving camera loses the initial map before they converge.
    detector_.resetOccupancy();
    std::size_t n_depths = 0;
    for (int i = 0; i < n_last_; ++i) {
      const FeatureMatch& m = last_matches_[static_cast<std::size_t>(i)];
      detector_.setOccupied(m.px.x(), m.px.y());
      if (n_depths < depth_scratch_.size()) depth_scratch_[n_depths++] = (T_c_w_ * map_.point(m.point).p_w).z();
    }
    medianAndMinDepth(depth_scratch_, n_depths, &last_median_depth_, &last_min_depth_);
    submitToMapper(true, frame_id);
  }
  cur_ = 1 - cur_;
  return Status::ok();
}

Status Tracker::initialiseFromPoints(const ImageView8& img, std::int64_t t_ns, const SE3& T_w_c,
                                     std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w) {
  if (px.size() > boot_level_.size()) {
    return {Errc::kInvalid, "Tracker::initialiseFromPoints: " + std::to_string(px.size()) +
                                " points exceed detector.max_corners = " + std::to_string(boot_level_.size())};
  }
  if (p_w.size() != px.size()) return {Errc::kInvalid, "Tracker::initialiseFromPoints: pixel and point counts differ"};
  ++frame_counter_;
  if (Status s = pyramids_[cur_].build(toPinhole(img)); !s) return s;
  std::fill(boot_level_.begin(), boot_level_.end(), 0);
  std::size_t m = 0;
  for (std::size_t i = 0; i < px.size(); ++i) {
    Eigen::Vector2f q;
    if (!undistort_.pinholePixel(px[i], &q) || !cam_.isInFrame(q.cast<double>()) || !inTrackedField(q)) continue;
    boot_px_[m] = q;
    boot_pw_[m] = p_w[i];
    ++m;
  }
  return bootstrap(frame_counter_, t_ns, T_w_c, m, config_.min_init_points);
}

Status Tracker::initialiseFromDepth(const ImageView8& img, std::int64_t t_ns, const SE3& T_w_c,
                                    const DepthSource& depth) {
  planar_.setPose(T_w_c);
  ++frame_counter_;
  if (Status s = pyramids_[cur_].build(toPinhole(img)); !s) return s;
  detector_.resetOccupancy();
  const int n = detector_.detect(pyramids_[cur_], corners_);
  std::size_t m = 0;
  for (int i = 0; i < n; ++i) {
    const vision::Corner& c = corners_[static_cast<std::size_t>(i)];
    double d = 0.0;
    const Eigen::Vector2f px(c.u, c.v);
    Eigen::Vector3d p_c;
    if (!inTrackedField(px) || !depthAtPinhole(depth, t_ns, px, &d) || !backProject(px, d, &p_c)) continue;
    boot_px_[m] = px;
    boot_pw_[m] = T_w_c * p_c;
    boot_level_[m] = c.level;
    ++m;
  }
  return bootstrap(frame_counter_, t_ns, T_w_c, m, config_.min_init_points);
}

int Tracker::seedNewPoints(map::KeyframeSlot kf, std::int64_t t_ns, const SE3& T_w_c) {
  const DepthSource* source = depth();
  if (source == nullptr) return 0;
  planar_.setPose(T_w_c);
  const int n = detector_.detect(pyramids_[cur_], corners_);
  int added = 0;
  for (int i = 0; i < n; ++i) {
    const vision::Corner& c = corners_[static_cast<std::size_t>(i)];
    double d = 0.0;
    const Eigen::Vector2f px(c.u, c.v);
    Eigen::Vector3d p_c;
    if (!inTrackedField(px) || !depthAtPinhole(*source, t_ns, px, &d) || !backProject(px, d, &p_c)) continue;
    const map::PointId id = map_.addPoint(T_w_c * p_c, kf, px, c.level);
    if (id == map::kInvalidId) break;
    ++added;
    if (n_last_ < static_cast<int>(last_matches_.size())) {
      last_matches_[static_cast<std::size_t>(n_last_++)] = FeatureMatch{id, px, c.level};
    }
  }
  return added;
}

}  // namespace flyvo::frontend
