#include "flyvo/odometry/odometry.h"

#include "flyvo/odometry/odometry_params.h"

#include <string>
#include <utility>

namespace flyvo::odometry {

using frontend::Tracker;
using frontend::TrackingState;
using initializer::Initializer;
using initializer::InitPoint;
using initializer::InitState;
using initializer::InitStep;
using initializer::TwoViewResult;

Status OdometryConfig::validate() const {
  if (Status s = tracker.validate(); !s) return s;
  if (Status s = initializer.validate(); !s) return s;
  return config::check(*this, "OdometryConfig.");
}

Status Odometry::configure(const OdometryConfig& config, const CameraModel& cam, mapping::MapperLink* mapper) {
  if (Status s = config.validate(); !s) return s;
  if (Status s = tracker_.configure(config.tracker, cam); !s) return s;
  inline_mapper_.reset();
  if (mapper == nullptr && config.tracker.use_depth_filter) {
    const CameraModel& tracking = tracker_.trackingCamera();
    auto link = mapping::SyncMapperLink::create(config.tracker.mapperConfig(tracking), tracking);
    if (!link) return {link.status().code(), "Tracker mapper: " + link.status().message()};
    inline_mapper_ = std::move(*link);
    mapper = inline_mapper_.get();
  }
  tracker_.setMapperLink(mapper);
  auto init = Initializer::create(config.initializer, cam);
  if (!init) return {init.status().code(), "initialiser: " + init.status().message()};
  initializer_.emplace(std::move(*init));
  config_ = config;
  cam_ = cam;
  reset_counter_ = 0;
  lost_frames_ = 0;
  const auto n = static_cast<std::size_t>(config.initializer.max_corners);
  init_px_.reserve(n);
  init_pw_.reserve(n);
  return Status::ok();
}

bool Odometry::setRelocaliser(mapping::RelocaliserPort* reloc) {
  relocaliser_ = tracker_.setRelocaliser(reloc) && reloc != nullptr;
  return relocaliser_ || reloc == nullptr;
}

OdometryResult Odometry::processFrame(const ImageView8& img, std::int64_t t_ns) {
  OdometryResult out;
  if (!initializer_) {
    out.frame.t_ns = t_ns;
    return out;
  }
  if (tracker_.depthSource() != nullptr || tracker_.state() == TrackingState::kTracking) {
    const bool initialising = tracker_.state() == TrackingState::kInitialising;
    out.frame = tracker_.processFrame(img, t_ns);
    lost_frames_ = out.frame.state == TrackingState::kLost ? 1 : 0;
    out.reset_counter = reset_counter_;
    // The planar model starts its map from the ground on this very frame.
    if (config_.tracker.motion_model == frontend::MotionModel::kPlanar && initialising &&
        out.frame.state == TrackingState::kTracking) {
      out.initialised_now = true;
      out.init_points = tracker_.map().numPoints();
    }
    return out;
  }
  if (tracker_.state() == TrackingState::kLost) {
    ++lost_frames_;
    if (relocaliser_) {
      // An answer to an earlier request (threaded mapper): rebuilt around that frame, so this
      // one is tracked against it at once.
      if (tracker_.pollRelocalisation() == Tracker::RelocOutcome::kResumed) {
        out.frame = tracker_.processFrame(img, t_ns);
        out.relocalised_now = true;
        lost_frames_ = out.frame.state == TrackingState::kLost ? 1 : 0;
        out.reset_counter = reset_counter_;
        return out;
      }
      if (tracker_.requestRelocalisation(img, t_ns) &&
          tracker_.pollRelocalisation() == Tracker::RelocOutcome::kResumed) {
        // Answered at once (inline mapper): this frame's pose is the relocalised one.
        out.frame.frame_id = 0;
        out.frame.t_ns = t_ns;
        out.frame.pose_valid = true;
        out.frame.is_keyframe = true;
        out.frame.T_w_c = tracker_.relocalisedPose().T_w_c;
        out.frame.state = tracker_.state();
        out.relocalised_now = true;
        lost_frames_ = 0;
        out.reset_counter = reset_counter_;
        return out;
      }
    }
    const int give_up = relocaliser_ ? config_.lost_reinit_frames_with_reloc : config_.lost_reinit_frames;
    if (give_up == 0 || lost_frames_ < give_up) {
      out.frame.t_ns = t_ns;
      out.frame.state = TrackingState::kLost;
      out.reset_counter = reset_counter_;
      return out;
    }
    // Give up on this map: a new world frame, at a new scale.
    tracker_.reset();
    initializer_->reset();
    ++reset_counter_;
    tracker_.setWorld(reset_counter_);
    lost_frames_ = 0;
  }
  out.frame.t_ns = t_ns;
  out.frame.state = tracker_.state();
  out.reset_counter = reset_counter_;
  const InitStep step = initializer_->addFrame(img, t_ns);
  last_init_reason_ = step.reason;
  if (step.state != InitState::kInitialised) return out;
  const TwoViewResult& tv = initializer_->result();
  // The reference camera is the world frame.
  const SE3 T_w_cur = tv.T_cur_ref.inverse();
  init_px_.clear();
  init_pw_.clear();
  for (const InitPoint& p : tv.points) {
    init_px_.push_back(p.px_cur.cast<float>());
    init_pw_.push_back(p.p_ref);
  }
  const Status s = tracker_.initialiseFromPoints(img, t_ns, T_w_cur, init_px_, init_pw_);
  if (!s) {
    last_refusal_ = s.message();
    initializer_->reset();
    return out;
  }
  out.frame.pose_valid = true;
  out.frame.is_keyframe = true;
  out.frame.T_w_c = T_w_cur;
  out.frame.state = tracker_.state();
  out.initialised_now = true;
  out.init_model = tv.model;
  out.init_points = static_cast<int>(tv.points.size());
  out.init_reference = StampedPose{initializer_->referenceTimeNs(), SE3()};
  return out;
}

}  // namespace flyvo::odometry
