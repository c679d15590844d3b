// The tracker's side of the mapper link: frames and keyframe seeds out, converged points and
// relocalisation answers in, and the map rebuilt around a relocalised pose.

#include <algorithm>
#include <utility>

#include "flyvo/frontend/tracker.h"

namespace flyvo::frontend {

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

void Tracker::describeKeyframe(mapping::MapperJob* job) {
  startSeeds(job);
  // The window as it is now: the mapper stops updating seeds whose keyframe left it.
  job->n_keyframe_ids = 0;
  for (int k = 0; k < map_.maxKeyframes() && job->n_keyframe_ids < static_cast<int>(job->keyframe_ids.size()); ++k) {
    const map::KeyframeSlot slot(k);
    if (map_.isKeyframe(slot)) {
      job->keyframe_ids[static_cast<std::size_t>(job->n_keyframe_ids++)] = map_.keyframe(slot).frame_id;
    }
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

// Seeds are keyed by the keyframe's frame id: map slots are recycled, frame ids are not.
void Tracker::submitToMapper(bool is_keyframe, std::uint64_t frame_id) {
  if (mapper_ == nullptr || depth() != nullptr) return;
  if (!is_keyframe && mapper_->activeSeeds() == 0) return;  // nothing to update
  mapping::MapperJob* job = mapper_->acquire();
  if (job == nullptr) {
    ++mapper_jobs_dropped_;
    if (is_keyframe) ++keyframes_unseeded_;
    return;
  }
  job->frame_id = frameId(frame_id);
  job->min_keyframe_id = map_first_frame_id_;
  job->T_w_c = T_c_w_.inverse();
  // A copy of the frame only when another thread runs the job.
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
  if (is_keyframe) describeKeyframe(job);
  mapper_->submit(job);
}

int Tracker::insertConverged() {
  if (mapper_ == nullptr) return 0;
  const int n = mapper_->poll(std::span<mapping::ConvergedMsg>(converged_));
  int added = 0;
  for (int i = 0; i < n; ++i) {
    const mapping::ConvergedMsg& c = converged_[static_cast<std::size_t>(i)];
    const map::KeyframeSlot kf = map_.findKeyframe(c.ref_keyframe_id);
    if (!kf.valid()) continue;  // its keyframe left the window, or an old world's
    if (map_.addPoint(Eigen::Vector3d(c.p_w[0], c.p_w[1], c.p_w[2]), kf, Eigen::Vector2f(c.px_ref[0], c.px_ref[1]),
                      c.level) == map::kInvalidId) {
      break;
    }
    ++added;
  }
  converged_points_ += added;
  return added;
}

// ------------------------------------------------------------------ relocalisation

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
  job->frame_id = frameId(frame_counter_);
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
  if (!m.success || m.frame_id != frameId(reloc_frame_id_)) return RelocOutcome::kFailed;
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
  // it pulls the pose onto that drift, so it is only the fallback when the inliers are too
  // few to track. (The count is checked here so that a refusal builds no error message on
  // this thread.)
  if (static_cast<int>(k) >= config_.min_inliers &&
      bootstrap(reloc_frame_id_, reloc_t_ns_, T_w_c, k, config_.min_inliers)) {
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
  SE3 T_c_w = T_c_w_guess;
  const PoseRefineStats ps = optimizeAgainstMatches(nm, &T_c_w);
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

}  // namespace flyvo::frontend
