// The replay loop: every frame through the odometry, free-running, counted.

#include <cstdio>
#include <filesystem>
#include <utility>

#include "flyvo/core/clock.h"
#include "session.h"

namespace flyvo::app {

namespace {

using frontend::TrackingState;

// Which frames the --blackout trials replace by black ones, and how many real frames have
// passed since the last one ended.
class Blackouts {
 public:
  explicit Blackouts(const std::vector<Blackout>& trials) : trials_(trials) {}

  // The image to track for the frame at t_ns: the camera's, or a black one.
  ImageView8 image(const hal::FrameView& fv) {
    if (t_first_ns_ < 0) t_first_ns_ = fv.meta.t_ns;
    const double t_rel_s = 1e-9 * static_cast<double>(fv.meta.t_ns - t_first_ns_);
    int in_blackout = -1;
    for (std::size_t b = 0; b < trials_.size(); ++b) {
      if (t_rel_s >= trials_[b].t0_s && t_rel_s < trials_[b].t0_s + trials_[b].duration_s) {
        in_blackout = static_cast<int>(b);
      }
    }
    if (in_blackout >= 0 && black_.width() != fv.gray8.width) black_ = Image8(fv.gray8.width, fv.gray8.height);
    if (in_blackout < 0 && last_ >= 0) ++frames_since_;
    if (in_blackout >= 0) {
      last_ = in_blackout;
      frames_since_ = 0;
    }
    return in_blackout >= 0 ? std::as_const(black_).view() : fv.gray8;
  }
  int last() const { return last_; }
  long framesSince() const { return frames_since_; }

 private:
  const std::vector<Blackout>& trials_;
  std::int64_t t_first_ns_ = -1;
  Image8 black_;
  int last_ = -1;
  long frames_since_ = 0;  // frames of real images since the last blackout ended
};

// Frames are named as everywhere else: the dataset's 0-based index, and the image's name.
std::string frameName(const ReplaySession& s, std::uint64_t index) {
  const std::vector<hal::DatasetFrame>& frames = s.camera->dataset().frames;
  std::string name = std::to_string(index);
  if (index < frames.size()) name += " (" + std::filesystem::path(frames[index].image_path).filename().string() + ")";
  return name;
}

void logFrame(const ReplaySession& s, std::uint64_t frame, const frontend::FrameResult& r) {
  const Eigen::Vector3d p = r.T_w_c.translation();
  std::fprintf(stderr,
               "frame %s t %lld %s%s matches %d inliers %d align it %d rms %.2f patches %d | "
               "reproj cand %d att %d fail warp/conv/photo %d/%d/%d | p %.4f %.4f %.4f\n",
               frameName(s, frame).c_str(), static_cast<long long>(r.t_ns), frontend::trackingStateName(r.state),
               r.is_keyframe ? " KF" : "", r.n_matches, r.n_inliers, r.align.iterations,
               static_cast<double>(r.align.rms_residual), r.align.valid_patches, r.reproject.candidates,
               r.reproject.attempts, r.reproject.fail_warp, r.reproject.fail_converge, r.reproject.fail_photo, p.x(),
               p.y(), p.z());
  if (s.relocaliser && r.state == TrackingState::kLost) {
    const reloc::RelocResult& rr = s.relocaliser->lastResult();
    std::fprintf(stderr,
                 "  reloc: %s (keyframe %lld, %d matches, %d inliers, rms %.2f px, bow %.3f; %d keyframes indexed)\n",
                 rr.reason, static_cast<long long>(rr.keyframe_id), rr.matches, rr.inliers, rr.rms_px, rr.bow_score,
                 s.relocaliser->relocaliser().size());
  }
}

// The odometry's answer for one frame, into the counts.
void count(const ReplaySession& s, std::uint64_t frame, const odometry::OdometryResult& o, const Blackouts& blackouts,
           ReplayStats* st) {
  const frontend::FrameResult& r = o.frame;
  const bool first_world = o.reset_counter == 0;
  if (!s.gt_depth) st->init_last_reason = initializer::initReasonName(s.odometry.lastInitReason());
  if (o.initialised_now) {
    ++st->init_attempts;
    st->init_done = true;
    // The reference frame's pose (the world origin) is known from now on: count it.
    if (first_world && o.init_reference) {
      st->estimate.push_back(*o.init_reference);
      if (s.loop_closer) st->estimate_vo.push_back(*o.init_reference);
      ++st->tracked;
    }
    std::fprintf(stderr, "flyvo-replay: initialised at frame %s: %s, %d points, reference t %lld ns, world %d\n",
                 frameName(s, frame).c_str(), initializer::twoViewModelName(o.init_model), o.init_points,
                 static_cast<long long>(o.init_reference ? o.init_reference->t_ns : 0), int{o.reset_counter});
  }
  st->reinits = o.reset_counter;
  if (o.relocalised_now) {
    ++st->relocalisations;
    st->reloc_events.push_back(RelocEvent{r.t_ns, blackouts.last(), blackouts.framesSince()});
  }
}

void countPose(const ReplaySession& s, const odometry::OdometryResult& o, ReplayStats* st) {
  const frontend::FrameResult& r = o.frame;
  if (r.pose_valid && o.reset_counter == 0) {
    ++st->tracked;
    if (s.loop_closer) {
      st->estimate_vo.push_back(StampedPose{r.t_ns, r.T_w_c});
      st->estimate.push_back(StampedPose{r.t_ns, s.loop_closer->publish(r.T_w_c)});
    } else {
      st->estimate.push_back(StampedPose{r.t_ns, r.T_w_c});
    }
  } else if (r.pose_valid) {
    ++st->later_world_poses;
  }
  if (r.is_keyframe) ++st->keyframes;
  if (r.state == TrackingState::kLost && st->last_state != TrackingState::kLost) ++st->lost_events;
  st->last_state = r.state;
}

// The keyframe of this frame through the loop closer; an accepted loop is logged and kept.
void closeLoops(ReplaySession& s, const odometry::OdometryResult& o, bool verbose, ReplayStats* st) {
  loop::LoopResult lr;
  if (!s.loop_tap->afterFrame(o.frame, &lr)) return;
  if (verbose && lr.match_id >= 0) {
    std::fprintf(stderr,
                 "  loop: keyframe %lld -> %lld: %s (%d matches, %d inliers, rms %.2f px, sigma %.4f / %.3f deg)\n",
                 static_cast<long long>(lr.query_id), static_cast<long long>(lr.match_id), lr.reason, lr.matches,
                 lr.inliers, lr.rms_px, lr.translation_sigma, lr.rotation_sigma_deg);
  }
  if (!lr.accepted || o.reset_counter != 0) return;
  st->loops.push_back(lr);
  const Sim3& S = s.loop_closer->T_world_odom();
  std::fprintf(stderr,
               "flyvo-replay: loop: keyframe %lld -> %lld (%d inliers of %d, rms %.2f px, scale %.4f); "
               "correction %d: T_world_odom scale %.4f, t %.3f %.3f %.3f\n",
               static_cast<long long>(lr.query_id), static_cast<long long>(lr.match_id), lr.inliers, lr.matches,
               lr.rms_px, lr.S_mc_qc.scale(), s.loop_closer->correctionCount(), S.scale(), S.translation().x(),
               S.translation().y(), S.translation().z());
}

}  // namespace

ReplayStats runReplay(ReplaySession& s, const ReplayArgs& args) {
  hal::ReplayCamera& camera = *s.camera;
  const frontend::Tracker& tracker = s.odometry.tracker();
  const std::size_t expected = camera.dataset().frames.size();
  ReplayStats st;
  st.estimate.reserve(expected + 1);
  st.track_ms.reserve(expected);
  Blackouts blackouts(args.blackouts);
  const std::int64_t wall0 = nowNs();
  for (;;) {
    hal::FrameView fv;
    const hal::DequeueResult dr = camera.dequeue(1'000'000'000, &fv);
    if (dr == hal::DequeueResult::kEndOfStream) break;
    if (dr == hal::DequeueResult::kTimeout) continue;
    if (dr != hal::DequeueResult::kFrame) {
      std::fprintf(stderr, "flyvo-replay: replay camera: %s\n", camera.lastError().toString().c_str());
      st.exit_code = 1;
      break;
    }
    const ImageView8 img = blackouts.image(fv);
    const std::int64_t t0 = nowNs();
    // Tracking time covers the tracker's frames; the initialiser's (KLT and RANSAC, not the
    // steady state) are summed apart.
    const bool ran_tracker = s.gt_depth || tracker.state() == TrackingState::kTracking;
    const odometry::OdometryResult o = s.odometry.processFrame(img, fv.meta.t_ns);
    count(s, fv.meta.sequence, o, blackouts, &st);
    const std::int64_t t1 = nowNs();
    const std::int64_t load_ns = s.gt_depth ? s.depth.takeLoadNs() : 0;
    camera.requeue(fv);
    if (ran_tracker) {
      st.track_ms.push_back(1e-6 * static_cast<double>(t1 - t0 - load_ns));
    } else {
      st.init_ms_total += 1e-6 * static_cast<double>(t1 - t0);
    }
    ++st.frames;
    if (s.loop_tap) closeLoops(s, o, args.verbose, &st);
    countPose(s, o, &st);
    if (args.verbose) logFrame(s, fv.meta.sequence, o.frame);
  }
  camera.stop();
  st.skipped = static_cast<long>(camera.stats().skipped);
  st.wall_s = 1e-9 * static_cast<double>(nowNs() - wall0);
  if (s.gt_depth && !s.depth.lastError().empty()) {
    std::fprintf(stderr, "flyvo-replay: depth source: %s\n", s.depth.lastError().c_str());
  }
  for (const std::string& m : camera.skipMessages()) std::fprintf(stderr, "flyvo-replay: skipped: %s\n", m.c_str());
  return st;
}

}  // namespace flyvo::app
