#include "flyvo/synth/synth_camera.h"

#include <algorithm>
#include <string>

#include "flyvo/core/clock.h"

namespace flyvo::synth {

SynthCamera::SynthCamera(const SequenceConfig& config) : config_(config), scenario_(sequenceScenario(config)) {
  config_.terrain = config_.effectiveTerrain();
}

SynthCamera::~SynthCamera() = default;

hal::ConfigResult SynthCamera::configure(hal::StreamConfig& config) {
  hal::ConfigResult result;
  std::string adjusted;
  const CameraModel& cam = config_.camera;
  if (config.width != cam.width || config.height != cam.height) {
    adjusted += "size " + std::to_string(config.width) + "x" + std::to_string(config.height) + " -> " +
                std::to_string(cam.width) + "x" + std::to_string(cam.height) + " (the camera model's); ";
    config.width = cam.width;
    config.height = cam.height;
  }
  if (config.format != hal::PixelFormat::kGray8) {
    adjusted += std::string("format ") + hal::pixelFormatName(config.format) + " -> gray8; ";
    config.format = hal::PixelFormat::kGray8;
  }
  if (!(config.fps > 0.0 && config.fps <= 1000.0)) {
    result.status = hal::ConfigStatus::kInvalid;
    result.message = "fps " + std::to_string(config.fps) + ": must be in (0, 1000]";
    return result;
  }
  config_.rate_hz = config.fps;
  const int buffers = std::clamp(config.buffer_count, 2, 16);
  if (buffers != config.buffer_count) {
    adjusted += "buffer_count " + std::to_string(config.buffer_count) + " -> " + std::to_string(buffers) + "; ";
    config.buffer_count = buffers;
  }
  if (Status s = config_.validate(); !s) {
    result.status = hal::ConfigStatus::kInvalid;
    result.message = s.message();
    return result;
  }
  auto terrain = Terrain::generate(config_.terrain);
  if (!terrain) {
    result.status = hal::ConfigStatus::kInvalid;
    result.message = terrain.status().message();
    return result;
  }
  terrain_ = std::move(*terrain);
  auto renderer = Renderer::create(*terrain_, cam);
  if (!renderer) {
    result.status = hal::ConfigStatus::kInvalid;
    result.message = renderer.status().message();
    return result;
  }
  renderer_ = std::move(*renderer);
  plan_ = planFrames(config_);
  buffers_.assign(static_cast<std::size_t>(buffers), Image8(cam.width, cam.height));
  in_use_.assign(static_cast<std::size_t>(buffers), 0);
  if (config_.write_depth) depth_.resize(cam.width, cam.height);
  configured_ = true;
  result.status = adjusted.empty() ? hal::ConfigStatus::kValid : hal::ConfigStatus::kAdjusted;
  result.message = adjusted;
  return result;
}

Status SynthCamera::start() {
  if (!configured_) return Status(Errc::kInvalid, "synth camera: start() before a successful configure()");
  next_tick_ = 0;
  have_last_ = false;
  std::fill(in_use_.begin(), in_use_.end(), 0);
  started_ = true;
  return Status::ok();
}

void SynthCamera::stop() { started_ = false; }

hal::DequeueResult SynthCamera::dequeue(std::int64_t /*timeout_ns*/, hal::FrameView* frame) {
  if (!started_ || frame == nullptr) {
    last_error_ = Status(Errc::kInvalid, "synth camera: dequeue() when not started or without a frame");
    return hal::DequeueResult::kError;
  }
  while (next_tick_ < plan_.size() && plan_[next_tick_].dropped) ++next_tick_;
  if (next_tick_ >= plan_.size()) return hal::DequeueResult::kEndOfStream;
  int slot = -1;
  for (std::size_t i = 0; i < in_use_.size(); ++i) {
    if (!in_use_[i]) {
      slot = static_cast<int>(i);
      break;
    }
  }
  // Every buffer is held by the caller: as a device would, nothing arrives until one returns.
  if (slot < 0) return hal::DequeueResult::kTimeout;
  const FramePlan& f = plan_[next_tick_++];
  SE3 poses[Renderer::kMaxBlurSamples];
  const int n = subFramePoses(config_, scenario_, f.t_ns, poses, Renderer::kMaxBlurSamples);
  const FrameParams params = frameParams(config_, f);
  Image8& buffer = buffers_[static_cast<std::size_t>(slot)];
  ImageViewT<float> depth = config_.write_depth ? depth_.view() : ImageViewT<float>{};
  const Status s = n == 1 ? renderer_->render(poses[0], params, buffer.view(), depth)
                          : renderer_->renderBlurred(poses, n, params, buffer.view(), depth);
  if (!s) {
    last_error_ = s;
    return hal::DequeueResult::kError;
  }
  in_use_[static_cast<std::size_t>(slot)] = 1;
  const auto sequence = static_cast<std::uint64_t>(f.index);
  hal::FrameView out;
  out.gray8 = buffer.view().asConst();
  out.meta.t_ns = f.t_ns;
  out.meta.t_exposure_mid_ns = f.t_ns;
  out.meta.t_received_ns = nowNs();
  out.meta.sequence = sequence;
  out.meta.dropped_before =
      have_last_ ? static_cast<std::uint32_t>(sequence - last_sequence_ - 1) : static_cast<std::uint32_t>(sequence);
  out.meta.exposure_us = config_.motion_blur ? static_cast<float>(config_.exposure_s * 1e6) : -1.0f;
  out.meta.gain_db = -1.0f;
  out.meta.buffer_index = slot;
  last_sequence_ = sequence;
  have_last_ = true;
  *frame = out;
  return hal::DequeueResult::kFrame;
}

void SynthCamera::requeue(const hal::FrameView& frame) {
  const int i = frame.meta.buffer_index;
  if (i >= 0 && static_cast<std::size_t>(i) < in_use_.size()) in_use_[static_cast<std::size_t>(i)] = 0;
}

SE3 SynthCamera::groundTruthTwc(std::int64_t t_ns) const {
  return scenario_.T_w_c(static_cast<double>(t_ns - config_.t0_ns) * 1e-9);
}

ImageViewT<const float> SynthCamera::lastDepth() const {
  if (!config_.write_depth) return {};
  return depth_.view();
}

}  // namespace flyvo::synth
