#include "flyvo/frontend/tracker.h"

#include <algorithm>
#include <chrono>
#include <string>
#include <utility>

#include "flyvo/frontend/tracker_params.h"
#include "flyvo/vision/camera_f.h"

namespace flyvo::frontend {
namespace {

std::int64_t nowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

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
  switch (state) {
    case TrackingState::kInitialising: return "initialising";
    case TrackingState::kTracking: return "tracking";
    case TrackingState::kLost: return "lost";
  }
  return "?";
}

Status TrackerConfig::validate() const { return config::check(*this, "TrackerConfig."); }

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
  cam_ = undistort_.active() ? undistort_.pinhole() : cam;
  undistorted_ = undistort_.active() ? Image8(cam.width, cam.height) : Image8();
  for (auto& p : pyramids_) {
    if (Status s = p.configure(cam.width, cam.height, config.pyramid_levels); !s) return s;
  }
  map::MapConfig mc = config.map;
  mc.width = cam.width;
  mc.height = cam.height;
  mc.pyramid_levels = config.pyramid_levels;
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
  own_mapper_.reset();
  mapper_ = nullptr;
  if (config.use_depth_filter) {
    auto link = mapping::SyncMapperLink::create(config.mapperConfig(cam_), cam_);
    if (!link) return {link.status().code(), "Tracker mapper: " + link.status().message()};
    own_mapper_ = std::move(*link);
    mapper_ = own_mapper_.get();
    converged_.resize(static_cast<std::size_t>(std::max(1, config.max_converged_per_frame)));
  }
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
  map_first_frame_id_ = static_cast<std::int64_t>(frame_counter_) + 1;
  reloc_frame_id_ = 0;  // an answer still in flight belongs to the old map: it will not match
  state_ = TrackingState::kInitialising;
  n_last_ = 0;
  have_last_ = false;
  T_c_w_ = SE3();
  T_last_w_ = SE3();
  T_cur_last_ = SE3();
}

ImageView8 Tracker::toPinhole(const ImageView8& img) {
  if (!undistort_.active() || img.width != cam_.width || img.height != cam_.height || img.data == nullptr) return img;
  undistort_.apply(img, undistorted_.view());
  return std::as_const(undistorted_).view();
}

bool Tracker::depthAtPinhole(const DepthSource& depth, std::int64_t t_ns, const Eigen::Vector2f& px,
                             double* d) const {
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

Status Tracker::bootstrap(std::uint64_t frame_id, std::int64_t t_ns, const SE3& T_w_c,
                          std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w,
                          std::span<const int> level, int min_points) {
  if (px.size() != p_w.size() || px.size() != level.size()) {
    return {Errc::kInvalid, "Tracker bootstrap: pixel and point counts differ"};
  }
  if (static_cast<int>(px.size()) < min_points) {
    return {Errc::kInvalid, "Tracker bootstrap: " + std::to_string(px.size()) + " points, need at least " +
                                std::to_string(min_points)};
  }
  map_.clear();
  map_first_frame_id_ = static_cast<std::int64_t>(frame_id);
  const map::KeyframeId kf = map_.addKeyframe(frame_id, t_ns, T_w_c, pyramids_[cur_]);
  if (kf == map::kInvalidId) return {Errc::kFull, "Tracker bootstrap: no keyframe slot"};
  n_last_ = 0;
  for (std::size_t i = 0; i < px.size(); ++i) {
    const map::PointId id = map_.addPoint(p_w[i], kf, px[i], level[i]);
    if (id == map::kInvalidId) break;
    if (n_last_ < static_cast<int>(last_matches_.size())) {
      last_matches_[static_cast<std::size_t>(n_last_++)] = FeatureMatch{id, px[i], level[i]};
    }
  }
  T_c_w_ = T_w_c.inverse();
  T_last_w_ = T_c_w_;
  T_cur_last_ = SE3();
  have_last_ = true;
  state_ = TrackingState::kTracking;
  if (depth_source_ == nullptr) {
    // The bootstrap keyframe seeds the depth filter too (SVO adds the initialiser's second
    // frame to it): without this the first new points wait for the second keyframe, and a
    // forward-moving camera loses the initial map before they converge.
    detector_.resetOccupancy();
    std::size_t n = 0;
    for (int i = 0; i < n_last_; ++i) {
      const FeatureMatch& m = last_matches_[static_cast<std::size_t>(i)];
      detector_.setOccupied(m.px.x(), m.px.y());
      if (n < depth_scratch_.size()) depth_scratch_[n++] = (T_c_w_ * map_.point(m.point).p_w).z();
    }
    medianAndMinDepth(depth_scratch_, n, &last_median_depth_, &last_min_depth_);
    submitToMapper(true, frame_id);
  }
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
  Status s = bootstrap(frame_counter_, t_ns, T_w_c, std::span<const Eigen::Vector2f>(boot_px_.data(), m),
                       std::span<const Eigen::Vector3d>(boot_pw_.data(), m), std::span<const int>(boot_level_.data(), m),
                       config_.min_init_points);
  if (s) cur_ = 1 - cur_;
  return s;
}

Status Tracker::initialiseFromDepth(const ImageView8& img, std::int64_t t_ns, const SE3& T_w_c,
                                    const DepthSource& depth) {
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
  Status s = bootstrap(frame_counter_, t_ns, T_w_c, std::span<const Eigen::Vector2f>(boot_px_.data(), m),
                       std::span<const Eigen::Vector3d>(boot_pw_.data(), m), std::span<const int>(boot_level_.data(), m),
                       config_.min_init_points);
  if (s) cur_ = 1 - cur_;
  return s;
}

int Tracker::seedNewPoints(map::KeyframeId kf, std::int64_t t_ns, const SE3& T_w_c) {
  if (!depth_source_) return 0;
  const int n = detector_.detect(pyramids_[cur_], corners_);
  int added = 0;
  for (int i = 0; i < n; ++i) {
    const vision::Corner& c = corners_[static_cast<std::size_t>(i)];
    double d = 0.0;
    const Eigen::Vector2f px(c.u, c.v);
    Eigen::Vector3d p_c;
    if (!inTrackedField(px) || !depthAtPinhole(*depth_source_, t_ns, px, &d) || !backProject(px, d, &p_c)) continue;
    const map::PointId id = map_.addPoint(T_w_c * p_c, kf, px, c.level);
    if (id == map::kInvalidId) break;
    ++added;
    if (n_last_ < static_cast<int>(last_matches_.size())) {
      last_matches_[static_cast<std::size_t>(n_last_++)] = FeatureMatch{id, px, c.level};
    }
  }
  return added;
}

void Tracker::startSeeds(mapping::MapperJob* job) {
  job->n_seeds = 0;
  if (!(last_median_depth_ > 0.0)) return;
  // Corners in cells not taken by tracked points (the occupancy was set by the caller).
  const int n = detector_.detect(pyramids_[cur_], corners_);
  std::size_t k = 0;
  for (std::size_t i = 0; i < static_cast<std::size_t>(n) && k < job->seed_px.size(); ++i) {
    const vision::Corner& c = corners_[i];
    if (!inTrackedField(Eigen::Vector2f(c.u, c.v))) continue;
    job->seed_px[k++] = mapping::SeedPixel{Eigen::Vector2d(c.u, c.v), c.level};
  }
  job->n_seeds = static_cast<int>(k);
  job->depth_mean = last_median_depth_;
  job->depth_min = std::max(0.1 * last_median_depth_, config_.seed_min_depth_ratio * last_min_depth_);
}

// Seeds are keyed by the keyframe's frame id: map slots are recycled, frame ids are not.
void Tracker::submitToMapper(bool is_keyframe, std::uint64_t frame_id) {
  if (mapper_ == nullptr || depth_source_ != nullptr) return;
  if (!is_keyframe && mapper_->activeSeeds() == 0) return;  // nothing to update
  mapping::MapperJob* job = mapper_->acquire();
  if (job == nullptr) {
    ++mapper_jobs_dropped_;
    if (is_keyframe) ++keyframes_unseeded_;
    return;
  }
  job->frame_id = static_cast<std::int64_t>(frame_id);
  job->min_keyframe_id = map_first_frame_id_;
  job->T_w_c = T_c_w_.inverse();
  // A copy of the frame (0.47 M instructions at 752x480) only when another thread runs the job.
  if (mapper_->runsInSubmit()) {
    job->borrowed_pyramid = &pyramids_[cur_];
  } else {
    job->borrowed_pyramid = nullptr;
    (void)job->pyramid.copyFrom(pyramids_[cur_]);
  }
  job->world = world_;
  job->relocalise = false;
  job->is_keyframe = is_keyframe;
  job->n_seeds = 0;
  job->n_kf_points = 0;
  job->n_keyframe_ids = -1;
  if (is_keyframe) {
    startSeeds(job);
    // The window as it is now: the mapper stops updating seeds whose keyframe left it.
    job->n_keyframe_ids = 0;
    for (int k = 0; k < map_.maxKeyframes() && job->n_keyframe_ids < static_cast<int>(job->keyframe_ids.size()); ++k) {
      if (map_.isKeyframe(k)) job->keyframe_ids[static_cast<std::size_t>(job->n_keyframe_ids++)] = static_cast<std::int64_t>(map_.keyframe(k).frame_id);
    }
    // The keyframe's tracked points (observed in it by addKeyframe): the relocaliser's 3-D.
    const auto cap = static_cast<int>(job->kf_px.size());
    for (int i = 0; i < n_last_ && job->n_kf_points < cap; ++i) {
      const FeatureMatch& m = last_matches_[static_cast<std::size_t>(i)];
      if (!map_.isPoint(m.point)) continue;
      job->kf_px[static_cast<std::size_t>(job->n_kf_points)] = m.px;
      job->kf_pw[static_cast<std::size_t>(job->n_kf_points)] = map_.point(m.point).p_w;
      ++job->n_kf_points;
    }
  }
  mapper_->submit(job);
}

bool Tracker::setRelocaliser(mapping::RelocaliserPort* reloc) {
  if (mapper_ == nullptr) return false;
  mapper_->setRelocaliser(reloc);
  have_relocaliser_ = reloc != nullptr;
  return true;
}

bool Tracker::requestRelocalisation(const ImageView8& img, std::int64_t t_ns) {
  if (!have_relocaliser_ || mapper_ == nullptr || reloc_pending_) return false;
  ++frame_counter_;
  if (!reloc_pyr_.build(toPinhole(img))) return false;
  mapping::MapperJob* job = mapper_->acquire();
  if (job == nullptr) {
    ++mapper_jobs_dropped_;
    return false;
  }
  reloc_frame_id_ = frame_counter_;
  reloc_t_ns_ = t_ns;
  job->frame_id = static_cast<std::int64_t>(frame_counter_);
  job->world = world_;
  job->min_keyframe_id = map_first_frame_id_;
  job->relocalise = true;
  job->is_keyframe = false;
  job->n_seeds = 0;
  job->n_kf_points = 0;
  job->borrowed_pyramid = nullptr;
  (void)job->pyramid.copyFrom(reloc_pyr_);
  reloc_pending_ = true;
  mapper_->submit(job);
  return true;
}

Tracker::RelocOutcome Tracker::pollRelocalisation() {
  if (!reloc_pending_) return RelocOutcome::kNone;
  mapping::RelocMsg& m = *reloc_msg_;
  if (!mapper_->pollReloc(&m)) return RelocOutcome::kPending;
  reloc_pending_ = false;
  if (!m.success || m.frame_id != static_cast<std::int64_t>(reloc_frame_id_)) return RelocOutcome::kFailed;
  const SE3 T_w_c(Eigen::Quaterniond(m.q_w_c[0], m.q_w_c[1], m.q_w_c[2], m.q_w_c[3]).normalized(),
                  Eigen::Vector3d(m.p_w_c[0], m.p_w_c[1], m.p_w_c[2]));
  const auto n = static_cast<std::size_t>(std::clamp(m.n_points, 0, mapping::kMaxRelocPoints));
  std::size_t k = 0;
  for (std::size_t i = 0; i < n && k < boot_px_.size(); ++i) {
    const Eigen::Vector2f px(m.px[i][0], m.px[i][1]);
    // The relocaliser matches corners over the whole raw image; the map it rebuilds keeps to
    // the field every other bootstrap keeps to (use_lens_rim).
    if (!inTrackedField(px)) continue;
    boot_px_[k] = px;
    boot_pw_[k] = Eigen::Vector3d(m.p_w[i][0], m.p_w[i][1], m.p_w[i][2]);
    boot_level_[k] = 0;
    ++k;
  }
  (void)pyramids_[cur_].copyFrom(reloc_pyr_);
  // The map is rebuilt around the request frame from the relocaliser's inliers: points of
  // the keyframes it indexed (the map where the camera is now), in the same world and at the
  // same scale. The window still held was built where tracking was lost, possibly far away
  // and after the drift since the place was first mapped; refining the recovered pose against
  // it pulls the pose onto that drift (on the revisit kidnaps the error grew from 1-3 cm to
  // 0.1-0.2 m that way), so it is only the fallback when the inliers are too few to track.
  // (The count is checked here so that a refusal builds no error message on this thread.)
  if (static_cast<int>(k) >= config_.min_inliers &&
      bootstrap(reloc_frame_id_, reloc_t_ns_, T_w_c, std::span<const Eigen::Vector2f>(boot_px_.data(), k),
                std::span<const Eigen::Vector3d>(boot_pw_.data(), k), std::span<const int>(boot_level_.data(), k),
                config_.min_inliers)) {
    cur_ = 1 - cur_;
    reloc_pose_ = StampedPose{reloc_t_ns_, T_w_c};
    return RelocOutcome::kResumed;
  }
  if (map_.numKeyframes() > 0 && refineAgainstMap(T_w_c.inverse())) {
    cur_ = 1 - cur_;
    state_ = TrackingState::kTracking;
    reloc_pose_ = StampedPose{reloc_t_ns_, T_c_w_.inverse()};
    return RelocOutcome::kResumed;
  }
  return RelocOutcome::kFailed;
}

bool Tracker::refineAgainstMap(const SE3& T_c_w_guess) {
  const ReprojectStats rs = reprojector_.reproject(map_, pyramids_[cur_], T_c_w_guess, reloc_frame_id_, matches_);
  const auto nm = static_cast<std::size_t>(rs.matches);
  for (std::size_t i = 0; i < nm; ++i) {
    const FeatureMatch& m = matches_[i];
    pose_obs_[i] = PoseObservation{map_.point(m.point).p_w, m.px.cast<double>(), m.level};
  }
  SE3 T_c_w = T_c_w_guess;
  const PoseRefineStats ps = optimizePose(cam_, std::span<const PoseObservation>(pose_obs_.data(), nm),
                                          std::span<std::uint8_t>(inlier_.data(), nm), config_.pose, &T_c_w);
  if (ps.inliers < config_.min_inliers) return false;
  T_c_w_ = T_c_w;
  n_last_ = 0;
  for (std::size_t i = 0; i < nm; ++i) {
    if (inlier_[i] && n_last_ < static_cast<int>(last_matches_.size())) {
      last_matches_[static_cast<std::size_t>(n_last_++)] = matches_[i];
    }
  }
  T_last_w_ = T_c_w_;
  T_cur_last_ = SE3();
  have_last_ = true;
  return true;
}

int Tracker::insertConverged() {
  if (mapper_ == nullptr) return 0;
  const int n = mapper_->poll(std::span<mapping::ConvergedMsg>(converged_));
  int added = 0;
  for (int i = 0; i < n; ++i) {
    const mapping::ConvergedMsg& c = converged_[static_cast<std::size_t>(i)];
    map::KeyframeId kf = map::kInvalidId;
    for (int k = 0; k < config_.map.max_keyframes; ++k) {
      if (map_.isKeyframe(k) && static_cast<std::int64_t>(map_.keyframe(k).frame_id) == c.ref_keyframe_id) {
        kf = k;
        break;
      }
    }
    if (kf == map::kInvalidId) continue;  // its keyframe left the window, or an old world's
    if (map_.addPoint(Eigen::Vector3d(c.p_w[0], c.p_w[1], c.p_w[2]), kf, Eigen::Vector2f(c.px_ref[0], c.px_ref[1]),
                      c.level) == map::kInvalidId) {
      break;
    }
    ++added;
  }
  converged_points_ += added;
  return added;
}

void Tracker::addKeyframe(FrameResult* result) {
  const SE3 T_w_c = T_c_w_.inverse();
  const map::KeyframeId kf = map_.addKeyframe(frame_counter_, t_ns_, T_w_c, pyramids_[cur_]);
  if (kf == map::kInvalidId) return;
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
  if (depth_source_ != nullptr) seedNewPoints(kf, t_ns_, T_w_c);
  result->is_keyframe = true;
}

void Tracker::track(FrameResult* result) {
  const vision::ImagePyramid& cur = pyramids_[cur_];
  const vision::ImagePyramid& last = pyramids_[1 - cur_];

  std::int64_t t0 = nowNs();
  insertConverged();
  std::size_t n_ref = 0;
  for (int i = 0; i < n_last_; ++i) {
    const FeatureMatch& m = last_matches_[static_cast<std::size_t>(i)];
    if (!map_.isPoint(m.point)) continue;
    p_ref_[n_ref++] = (T_last_w_ * map_.point(m.point).p_w).cast<float>();
  }
  SE3 T_cur_last = config_.constant_velocity_prior ? T_cur_last_ : SE3();
  result->align = aligner_.align(last, cur, std::span<const Eigen::Vector3f>(p_ref_.data(), n_ref), &T_cur_last);
  T_c_w_ = T_cur_last * T_last_w_;
  std::int64_t t1 = nowNs();
  result->times.sparse_align = t1 - t0;

  const ReprojectStats rs = reprojector_.reproject(map_, cur, T_c_w_, frame_counter_, matches_);
  const auto nm = static_cast<std::size_t>(rs.matches);
  result->n_matches = rs.matches;
  result->reproject = rs;
  t0 = nowNs();
  result->times.reproject = t0 - t1;

  for (std::size_t i = 0; i < nm; ++i) {
    const FeatureMatch& m = matches_[i];
    pose_obs_[i] = PoseObservation{map_.point(m.point).p_w, m.px.cast<double>(), m.level};
  }
  SE3 T_c_w = T_c_w_;
  const PoseRefineStats ps = optimizePose(cam_, std::span<const PoseObservation>(pose_obs_.data(), nm),
                                          std::span<std::uint8_t>(inlier_.data(), nm), config_.pose, &T_c_w);
  result->n_inliers = ps.inliers;
  result->n_outliers = ps.outliers;
  result->quality = std::min(1.0f, static_cast<float>(ps.inliers) / static_cast<float>(config_.reproject.max_features));
  t1 = nowNs();
  result->times.pose = t1 - t0;
  if (ps.inliers < config_.min_inliers) {
    state_ = TrackingState::kLost;
    result->pose_valid = false;
    return;
  }
  T_c_w_ = T_c_w;
  std::size_t n_in = 0;
  for (std::size_t i = 0; i < nm; ++i) {
    if (inlier_[i]) matches_[n_in++] = matches_[i];
  }

  // Structure: a rotating window over the inliers, so every point is refined now and then.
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
  t0 = nowNs();
  result->times.structure = t0 - t1;

  T_cur_last_ = T_c_w_ * T_last_w_.inverse();
  n_last_ = 0;
  for (std::size_t i = 0; i < n_in; ++i) {
    last_matches_[static_cast<std::size_t>(n_last_++)] = matches_[i];
    depth_scratch_[i] = (T_c_w_ * map_.point(matches_[i].point).p_w).z();
  }
  // The scene depth is the median (as in SVO), not the mean: a forward-moving camera keeps
  // points near the focus of expansion at many times the typical depth, and their mean
  // spaced the keyframes so far apart that the map ran out before the next one.
  double median_depth = 0.0;
  double min_depth = 0.0;
  medianAndMinDepth(depth_scratch_, n_in, &median_depth, &min_depth);
  last_median_depth_ = median_depth;
  last_min_depth_ = min_depth;
  const Eigen::Vector3d center = T_c_w_.inverse().translation();
  const map::KeyframeId nearest = map_.nearestKeyframe(center);
  if (nearest == map::kInvalidId ||
      (map_.keyframe(nearest).center() - center).norm() > config_.keyframe_distance_ratio * median_depth) {
    addKeyframe(result);
  }
  submitToMapper(result->is_keyframe, frame_counter_);
  result->times.keyframe = nowNs() - t0;
  result->pose_valid = true;
}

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
  } else if (depth_source_ != nullptr) {
    // (Re-)initialise where the camera was last believed to be, so the trajectory continues.
    const SE3 T_w_c = have_last_ ? T_c_w_.inverse() : SE3();
    --frame_counter_;  // initialiseFromDepth counts the frame itself
    if (initialiseFromDepth(img, t_ns, T_w_c, *depth_source_)) {
      result.pose_valid = true;
      result.is_keyframe = true;
      result.state = state_;
      result.T_w_c = T_w_c;
      result.times.total = nowNs() - t_start;
      return result;  // initialiseFromDepth already advanced to the next buffer
    }
  }
  result.state = state_;
  result.T_w_c = T_c_w_.inverse();
  if (result.pose_valid) T_last_w_ = T_c_w_;
  cur_ = 1 - cur_;
  result.times.total = nowNs() - t_start;
  return result;
}

}  // namespace flyvo::frontend
