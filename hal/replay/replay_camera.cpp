#include "flyvo/hal/replay/replay_camera.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "flyvo/core/clock.h"

namespace flyvo::hal {

namespace {

std::string sizeText(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

}  // namespace

ReplayCamera::ReplayCamera(Dataset dataset, ReplayOptions options) : dataset_(std::move(dataset)), options_(options) {}

ReplayCamera::~ReplayCamera() = default;

ConfigResult ReplayCamera::configure(StreamConfig& config) {
  ConfigResult result;
  result.status = ConfigStatus::kInvalid;
  if (started_) {
    result.message = "replay: configure() while streaming; stop() first";
    return result;
  }
  for (std::size_t i = 0; i < buffers_.size(); ++i) {
    if (in_use_[i].load(std::memory_order_acquire)) {
      result.message = "replay: configure() while buffer " + std::to_string(i) + " is still dequeued; requeue it first";
      return result;
    }
  }
  if (dataset_.frames.empty()) {
    result.message = "replay: dataset " + dataset_.root + " has no frames";
    return result;
  }
  if (Status s = dataset_.camera.validate(); !s) {
    result.message = "replay: calibration " + dataset_.calibration_path + ": " + s.message();
    return result;
  }
  if (options_.first_frame >= dataset_.frames.size()) {
    result.message = "replay: ReplayOptions.first_frame " + std::to_string(options_.first_frame) +
                     " is past the last frame (" + std::to_string(dataset_.frames.size()) + " frames)";
    return result;
  }

  std::string changes;
  auto note = [&changes](const std::string& what) {
    if (!changes.empty()) changes += "; ";
    changes += what;
  };
  const int width = dataset_.camera.width;
  const int height = dataset_.camera.height;
  if (config.width != width || config.height != height) {
    note("size " + sizeText(config.width, config.height) + " -> " + sizeText(width, height) + " (the dataset's)");
    config.width = width;
    config.height = height;
  }
  if (config.format != PixelFormat::kGray8 || !config.deliver_gray8) {
    note("format -> 8-bit grey (replay decodes to grey)");
    config.format = PixelFormat::kGray8;
    config.deliver_gray8 = true;
  }
  const double rate = dataset_.rate_hz;
  if (rate > 0.0 && std::fabs(config.fps - rate) > 1e-6 * rate) {
    note("fps " + std::to_string(config.fps) + " -> " + std::to_string(rate) + " (the recorded rate)");
    config.fps = rate;
  }
  const int count = std::clamp(config.buffer_count, kMinBuffers, kMaxBuffers);
  if (count != config.buffer_count) {
    note("buffer_count " + std::to_string(config.buffer_count) + " -> " + std::to_string(count));
    config.buffer_count = count;
  }
  if (config.exposure_us > 0.0 || config.gain_db >= 0.0) {
    note("exposure and gain are fixed by the recording");
    config.exposure_us = 0.0;
    config.gain_db = -1.0;
  }

  // The one allocation of the stream: every buffer at the dataset's size.
  buffers_.assign(static_cast<std::size_t>(count), Image8(width, height));
  in_use_ = std::make_unique<std::atomic<bool>[]>(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) in_use_[static_cast<std::size_t>(i)].store(false, std::memory_order_relaxed);
  skip_messages_.reserve(16);
  config_ = config;
  configured_ = true;

  result.status = changes.empty() ? ConfigStatus::kValid : ConfigStatus::kAdjusted;
  result.message = changes;
  return result;
}

Status ReplayCamera::start() {
  if (!configured_) return last_error_ = Status(Errc::kInvalid, "replay: start() before configure()");
  if (started_) return Status::ok();
  for (std::size_t i = 0; i < buffers_.size(); ++i) {
    if (in_use_[i].load(std::memory_order_acquire)) {
      return last_error_ = Status(Errc::kInvalid, "replay: start() while buffer " + std::to_string(i) +
                                                      " is still dequeued; requeue it first");
    }
  }
  next_index_ = options_.first_frame;
  end_index_ = options_.max_frames == 0 ? dataset_.frames.size()
                                        : std::min(dataset_.frames.size(), options_.first_frame + options_.max_frames);
  last_sequence_ = static_cast<std::int64_t>(options_.first_frame) - 1;
  stats_ = {};
  skip_messages_.clear();
  last_error_ = Status::ok();
  started_ = true;
  return Status::ok();
}

void ReplayCamera::stop() { started_ = false; }

int ReplayCamera::findFreeBuffer() const {
  for (std::size_t i = 0; i < buffers_.size(); ++i) {
    if (!in_use_[i].load(std::memory_order_acquire)) return static_cast<int>(i);
  }
  return -1;
}

bool ReplayCamera::decodeNext(int buffer, std::size_t* index) {
  while (next_index_ < end_index_) {
    const std::size_t i = next_index_++;
    Status s = loadFrame(dataset_, i, buffers_[static_cast<std::size_t>(buffer)].view());
    if (s) {
      *index = i;
      return true;
    }
    // Skipping is the failure path, so the message may allocate.
    ++stats_.skipped;
    skip_messages_.push_back("frame " + std::to_string(i) + ": " + s.message());
    last_error_ = std::move(s);
  }
  return false;
}

DequeueResult ReplayCamera::dequeue(std::int64_t timeout_ns, FrameView* frame) {
  if (!started_ || frame == nullptr) {
    last_error_ = Status(Errc::kInvalid, frame == nullptr ? "replay: dequeue() with a null FrameView"
                                                          : "replay: dequeue() before start()");
    return DequeueResult::kError;
  }
  const std::int64_t deadline = timeout_ns < 0 ? INT64_MAX : nowNs() + timeout_ns;
  int free_buffer = findFreeBuffer();
  // Every buffer is borrowed: wait for a requeue from the consumer, as a driver would.
  while (free_buffer < 0) {
    if (nowNs() >= deadline) {
      last_error_ = Status(Errc::kTimeout,
                           "replay: all " + std::to_string(buffers_.size()) + " buffers are dequeued; requeue one");
      return DequeueResult::kTimeout;
    }
    sleepUntilNs(std::min(deadline, nowNs() + 100'000));
    free_buffer = findFreeBuffer();
  }
  std::size_t index = 0;
  if (!decodeNext(free_buffer, &index)) {
    last_error_ =
        Status(Errc::kEndOfStream, "replay: end of " + dataset_.root + " after " + std::to_string(stats_.delivered) +
                                       " frames (" + std::to_string(stats_.skipped) + " skipped)");
    return DequeueResult::kEndOfStream;
  }
  const auto buffer = static_cast<std::size_t>(free_buffer);
  in_use_[buffer].store(true, std::memory_order_release);
  const auto sequence = static_cast<std::int64_t>(index);
  frame->gray8 = buffers_[buffer].view().asConst();
  frame->gray16 = {};
  frame->meta = {};
  frame->meta.t_ns = dataset_.frames[index].t_ns;
  frame->meta.t_received_ns = nowNs();
  frame->meta.sequence = static_cast<std::uint64_t>(sequence);
  frame->meta.dropped_before = static_cast<std::uint32_t>(sequence - last_sequence_ - 1);
  frame->meta.buffer_index = static_cast<int>(buffer);
  last_sequence_ = sequence;
  ++stats_.delivered;
  return DequeueResult::kFrame;
}

void ReplayCamera::requeue(const FrameView& frame) {
  const int index = frame.meta.buffer_index;
  if (index < 0 || static_cast<std::size_t>(index) >= buffers_.size()) return;
  in_use_[static_cast<std::size_t>(index)].store(false, std::memory_order_release);
}

}  // namespace flyvo::hal
