#include "flyvo/hal/v4l2/v4l2_camera.h"

#include <fcntl.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>

#include "flyvo/core/clock.h"
#include "flyvo/hal/messages.h"
#include "v4l2_formats.h"

namespace flyvo::hal {

namespace {

std::int64_t timevalToNs(const timeval& tv) {
  return static_cast<std::int64_t>(tv.tv_sec) * 1'000'000'000 + static_cast<std::int64_t>(tv.tv_usec) * 1000;
}

}  // namespace

V4l2Camera::V4l2Camera(V4l2Options options)
    : options_(std::move(options)),
      sys_(options_.syscalls != nullptr ? options_.syscalls : &libcV4l2Syscalls()),
      backoff_(options_.reconnect_initial_ns, options_.reconnect_max_ns) {}

V4l2Camera::~V4l2Camera() {
  stop();
  releaseBuffers();
  closeDevice();
}

int V4l2Camera::xioctl(unsigned long request, void* arg) {
  int r;
  do {
    r = sys_->ioctl(fd_, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

Status V4l2Camera::ioError(const char* call, int err) const {
  return Status(Errc::kIo, formatText("%s failed on %s: %s (%s)", call, options_.device_path.c_str(), errnoName(err),
                                      std::strerror(err)));
}

Status V4l2Camera::open() {
  if (fd_ >= 0) return Status::ok();
  const int fd = sys_->open(options_.device_path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    const Errc code = (err == ENOENT || err == ENODEV || err == ENXIO) ? Errc::kNotFound : Errc::kIo;
    return Status(code, formatText("cannot open V4L2 device %s: %s (%s)", options_.device_path.c_str(), errnoName(err),
                                   std::strerror(err)));
  }
  fd_ = fd;
  v4l2_capability cap{};
  if (xioctl(VIDIOC_QUERYCAP, &cap) < 0) {
    const int err = errno;
    closeDevice();
    return Status(Errc::kIo, formatText("VIDIOC_QUERYCAP failed on %s: %s (is it a V4L2 node?)",
                                        options_.device_path.c_str(), errnoName(err)));
  }
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    closeDevice();
    return Status(Errc::kUnsupported, formatText("%s is not a single-planar video capture device (device caps 0x%08x)",
                                                 options_.device_path.c_str(), caps));
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    closeDevice();
    return Status(Errc::kUnsupported, formatText("%s does not support streaming I/O (device caps 0x%08x)",
                                                 options_.device_path.c_str(), caps));
  }
  driver_.assign(reinterpret_cast<const char*>(cap.driver),
                 strnlen(reinterpret_cast<const char*>(cap.driver), sizeof cap.driver));
  card_.assign(reinterpret_cast<const char*>(cap.card),
               strnlen(reinterpret_cast<const char*>(cap.card), sizeof cap.card));
  state_ = State::kOpen;
  return Status::ok();
}

void V4l2Camera::closeDevice() {
  if (fd_ >= 0) sys_->close(fd_);
  fd_ = -1;
  if (state_ != State::kDisconnected) state_ = State::kClosed;
}

ConfigResult V4l2Camera::configure(StreamConfig& config) {
  if (state_ == State::kStreaming) {
    return {ConfigStatus::kInvalid, "configure() while streaming on " + options_.device_path + "; call stop() first"};
  }
  if (with_user_count_ > 0) {
    return {ConfigStatus::kInvalid,
            formatText("%d frame(s) from %s are still borrowed; requeue them before configure()", with_user_count_,
                       options_.device_path.c_str())};
  }
  if (config.width <= 0 || config.height <= 0) {
    return {ConfigStatus::kInvalid, formatText("stream size must be positive, got %dx%d", config.width, config.height)};
  }
  return configureOpen(config);
}

ConfigResult V4l2Camera::configureOpen(StreamConfig& config) {
  std::string adjusted;
  clampBufferCount(config, kMinBuffers, kMaxBuffers, "V4L2", &adjusted);
  if (Status s = open(); !s) return {ConfigStatus::kInvalid, s.toString()};
  releaseBuffers();
  state_ = State::kOpen;

  if (Status s = negotiateFormat(config, &adjusted); !s) return {ConfigStatus::kInvalid, s.toString()};
  applyFrameInterval(config, &adjusted);
  applyControls(config, &adjusted);
  if (Status s = allocateBuffers(config, &adjusted); !s) {
    releaseBuffers();
    return {ConfigStatus::kInvalid, s.toString()};
  }
  config_ = config;
  have_config_ = true;
  state_ = State::kConfigured;
  return adjustedOrValid(std::move(adjusted));
}

Status V4l2Camera::start() {
  if (state_ == State::kStreaming) return Status::ok();
  if (state_ == State::kDisconnected) {
    if (tryReconnect(nowNs())) return Status::ok();
    return last_error_;
  }
  if (state_ != State::kConfigured) {
    return Status(Errc::kInvalid, "start() on " + options_.device_path + " before a successful configure()");
  }
  for (int i = 0; i < buffer_count_; ++i) {
    if (buffers_[static_cast<std::size_t>(i)].with_user) continue;  // queued when the caller requeues it
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = static_cast<std::uint32_t>(i);
    if (xioctl(VIDIOC_QBUF, &b) < 0) return last_error_ = ioError("VIDIOC_QBUF", errno);
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(VIDIOC_STREAMON, &type) < 0) return last_error_ = ioError("VIDIOC_STREAMON", errno);
  state_ = State::kStreaming;
  return Status::ok();
}

void V4l2Camera::stop() {
  if (state_ != State::kStreaming) return;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  xioctl(VIDIOC_STREAMOFF, &type);  // returns every queued buffer to us; nothing to undo on error
  state_ = State::kConfigured;
}

DequeueResult V4l2Camera::markDisconnected(const char* call, int err) {
  ++stats_.disconnects;
  last_error_ =
      Status(Errc::kDisconnected, formatText("V4L2 device %s went away mid-stream (%s from %s) after %llu frames%s",
                                             options_.device_path.c_str(), errnoName(err), call,
                                             static_cast<unsigned long long>(stats_.frames),
                                             options_.auto_reconnect ? "; reopening on a back-off" : ""));
  state_ = State::kDisconnected;
  backoff_.reset();
  backoff_.failed(nowNs());
  return DequeueResult::kDisconnected;
}

bool V4l2Camera::tryReconnect(std::int64_t now_ns) {
  ++stats_.reconnect_attempts;
  releaseBuffers();
  closeDevice();
  StreamConfig config = config_;
  const ConfigResult r =
      have_config_ ? configureOpen(config) : ConfigResult{ConfigStatus::kInvalid, "never configured"};
  Status started = r.status == ConfigStatus::kInvalid ? Status(Errc::kDisconnected, r.message) : Status::ok();
  if (started) {
    sequence_.rebase();  // the driver restarts its counter with the new stream
    started = start();
  }
  if (!started) {
    releaseBuffers();
    closeDevice();
    state_ = State::kDisconnected;
    backoff_.failed(now_ns);
    last_error_ = Status(Errc::kDisconnected,
                         formatText("V4L2 device %s is disconnected; reopen attempt %d failed: %s",
                                    options_.device_path.c_str(), backoff_.attempts(), started.message().c_str()));
    return false;
  }
  ++stats_.reconnects;
  backoff_.reset();
  return true;
}

DequeueResult V4l2Camera::dequeue(std::int64_t timeout_ns, FrameView* frame) {
  if (frame == nullptr) {
    last_error_ = Status(Errc::kInvalid, "dequeue() needs a FrameView to fill");
    return DequeueResult::kError;
  }
  std::int64_t now = nowNs();
  const std::int64_t deadline = now + std::max<std::int64_t>(0, timeout_ns);
  if (state_ == State::kDisconnected) {
    if (!options_.auto_reconnect || with_user_count_ > 0) return DequeueResult::kDisconnected;
    if (!backoff_.due(now)) {
      sleepForNs(std::min(backoff_.nextAttemptNs(), deadline) - now);
      now = nowNs();
      if (!backoff_.due(now)) return DequeueResult::kDisconnected;
    }
    if (!tryReconnect(now)) return DequeueResult::kDisconnected;
    now = nowNs();
  }
  if (state_ != State::kStreaming) {
    last_error_ = Status(Errc::kInvalid, "dequeue() on " + options_.device_path + " while not streaming");
    return DequeueResult::kError;
  }
  // Past the deadline the loop still takes a frame that is already there (poll with 0 ms),
  // but gives up after a few rounds so a device that keeps saying "readable" yet answers
  // EAGAIN cannot spin forever.
  int late_rounds = 0;
  for (;;) {
    if (now >= deadline && ++late_rounds > 4) {
      ++stats_.timeouts;
      return DequeueResult::kTimeout;
    }
    const std::int64_t remaining_ns = std::max<std::int64_t>(0, deadline - now);
    pollfd p{};
    p.fd = fd_;
    p.events = POLLIN;
    const int timeout_ms = static_cast<int>((remaining_ns + 999'999) / 1'000'000);
    const int r = sys_->poll(&p, 1, timeout_ms);
    if (r < 0) {
      if (errno == EINTR) {
        now = nowNs();
        continue;
      }
      last_error_ = ioError("poll", errno);
      return DequeueResult::kError;
    }
    if (r == 0) {
      ++stats_.timeouts;
      return DequeueResult::kTimeout;
    }
    // Readable, or POLLERR/POLLHUP: DQBUF says which.
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (xioctl(VIDIOC_DQBUF, &b) < 0) {
      const int err = errno;
      if (err == EAGAIN) {
        ++stats_.eagain;
        now = nowNs();
        continue;
      }
      if (err == ENODEV || err == ENXIO) return markDisconnected("VIDIOC_DQBUF", err);
      last_error_ = ioError("VIDIOC_DQBUF", err);
      return DequeueResult::kError;
    }
    const int index = static_cast<int>(b.index);
    if (index < 0 || index >= buffer_count_ || buffers_[static_cast<std::size_t>(index)].with_user) {
      last_error_ =
          Status(Errc::kIo, formatText("VIDIOC_DQBUF on %s returned buffer %d, which was not queued (%d buffers)",
                                       options_.device_path.c_str(), index, buffer_count_));
      return DequeueResult::kError;
    }
    const std::size_t needed = static_cast<std::size_t>(bytes_per_line_) * static_cast<std::size_t>(config_.height);
    const bool truncated = b.bytesused != 0 && b.bytesused < needed;
    if ((b.flags & V4L2_BUF_FLAG_ERROR) || truncated) {
      // A corrupt frame still consumed a sequence number, so the next good one shows the gap.
      ++stats_.error_buffers;
      if (xioctl(VIDIOC_QBUF, &b) < 0) {
        const int err = errno;
        if (err == ENODEV || err == ENXIO) return markDisconnected("VIDIOC_QBUF", err);
        last_error_ = ioError("VIDIOC_QBUF", err);
        return DequeueResult::kError;
      }
      now = nowNs();
      continue;
    }

    deliver(b, frame);
    return DequeueResult::kFrame;
  }
}

void V4l2Camera::deliver(const v4l2_buffer& b, FrameView* frame) {
  const int index = static_cast<int>(b.index);
  const SequenceTracker::Step step = sequence_.update(b.sequence);
  ++stats_.frames;
  stats_.dropped += step.dropped_before;
  FrameMeta& meta = frame->meta;
  meta = FrameMeta{};
  meta.t_received_ns = nowNs();
  if (timestamps_monotonic_ && (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
    meta.t_ns = timevalToNs(b.timestamp);
    if ((b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE && exposure_us_ > 0.0f) {
      meta.t_exposure_mid_ns = meta.t_ns + static_cast<std::int64_t>(exposure_us_ * 500.0f);
    }
  } else {
    ++stats_.non_monotonic_timestamps;
    meta.t_ns = meta.t_received_ns;
  }
  meta.sequence = step.sequence;
  meta.dropped_before = step.dropped_before;
  meta.exposure_us = exposure_us_;
  meta.gain_db = gain_db_;
  meta.buffer_index = index;
  fillFrame(index, b.bytesused, frame);
  buffers_[static_cast<std::size_t>(index)].with_user = true;
  ++with_user_count_;
}

void V4l2Camera::requeue(const FrameView& frame) {
  const int index = frame.meta.buffer_index;
  if (index < 0 || index >= buffer_count_ || !buffers_[static_cast<std::size_t>(index)].with_user) {
    last_error_ = Status(Errc::kInvalid, formatText("requeue() of buffer %d on %s, which is not dequeued", index,
                                                    options_.device_path.c_str()));
    return;
  }
  buffers_[static_cast<std::size_t>(index)].with_user = false;
  --with_user_count_;
  if (state_ != State::kStreaming) return;  // queued again at the next start()
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = static_cast<std::uint32_t>(index);
  if (xioctl(VIDIOC_QBUF, &b) < 0) {
    const int err = errno;
    if (err == ENODEV || err == ENXIO) {
      markDisconnected("VIDIOC_QBUF", err);
      return;
    }
    last_error_ = ioError("VIDIOC_QBUF", err);
  }
}

}  // namespace flyvo::hal
