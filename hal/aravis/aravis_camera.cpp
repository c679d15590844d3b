#include "flyvo/hal/aravis/aravis_camera.h"

#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "aravis_device.h"
#include "aravis_reconnect.h"
#include "aravis_stream.h"
#include "flyvo/core/clock.h"
#include "flyvo/hal/messages.h"
#include "flyvo/hal/sequence_tracker.h"

namespace flyvo::hal {

// The camera's state machine over its three parts: the device (control), the stream (buffers)
// and the reconnect worker.
struct AravisCamera::Impl {
  enum class State { kClosed, kOpen, kConfigured, kStreaming, kDisconnected };

  explicit Impl(AravisOptions o) : options(std::move(o)) {}

  AravisOptions options;
  AravisDevice device{options};
  AravisStream stream{options};
  State state = State::kClosed;

  StreamConfig config;  // what the camera granted, kept for reconnects
  bool have_config = false;
  SequenceTracker sequence{16, true};
  bool wide_ids = false;
  bool reconnecting = false;
  AravisStats stats;
  Status last_error;
  std::int64_t last_frame_ns = 0;
  std::int64_t last_probe_ns = 0;
  // Declared last: destroyed (and so joined) before the device and stream it may use.
  ReconnectWorker worker;

  const char* label() const { return device.label(); }

  Status open() {
    if (device.isOpen()) return Status::ok();
    if (Status s = device.open(); !s) return s;
    if (state != State::kDisconnected) state = State::kOpen;
    return Status::ok();
  }

  // `alive`: the camera still answers, so a running acquisition is stopped properly.
  void destroyStream(bool alive) {
    if (stream.exists() && alive && state == State::kStreaming) device.stopAcquisition();
    stream.destroy();
  }

  void closeCamera(bool alive) {
    destroyStream(alive);
    device.close();
    if (state != State::kDisconnected) state = State::kClosed;
  }

  ConfigResult configure(StreamConfig& cfg) {
    if (state == State::kStreaming) {
      return {ConfigStatus::kInvalid,
              formatText("configure() while camera '%s' is streaming; call stop() first", label())};
    }
    if (stream.borrowedCount() > 0) {
      return {ConfigStatus::kInvalid,
              formatText("%d frame(s) from '%s' are still borrowed; requeue them before configure()",
                         stream.borrowedCount(), label())};
    }
    if (cfg.width <= 0 || cfg.height <= 0) {
      return {ConfigStatus::kInvalid, formatText("stream size must be positive, got %dx%d", cfg.width, cfg.height)};
    }
    std::string adjusted;
    clampBufferCount(cfg, kMinBuffers, kMaxBuffers, "Aravis", &adjusted);
    if (Status s = open(); !s) return {ConfigStatus::kInvalid, s.toString()};
    destroyStream(true);
    state = State::kOpen;
    if (Status s = device.applyConfig(cfg, &adjusted); !s) return {ConfigStatus::kInvalid, s.toString()};
    if (Status s = stream.create(device, cfg); !s) {
      destroyStream(true);
      return {ConfigStatus::kInvalid, s.toString()};
    }
    config = cfg;
    have_config = true;
    state = State::kConfigured;
    return adjustedOrValid(std::move(adjusted));
  }

  Status start() {
    if (state == State::kStreaming) return Status::ok();
    if (state == State::kDisconnected) {
      std::string why;
      worker.countAttempt();
      if (reopenOnce(&why)) {
        ++stats.reconnects;
        return Status::ok();
      }
      return Status(Errc::kDisconnected,
                    formatText("Aravis camera '%s' is disconnected; reopen failed: %s", label(), why.c_str()));
    }
    if (state != State::kConfigured) {
      return Status(Errc::kInvalid, formatText("start() on camera '%s' before a successful configure()", label()));
    }
    stream.queueFree();
    if (reconnecting) {
      sequence.rebase();
    } else {
      sequence.setCounter(16, true);
      wide_ids = false;
    }
    device.clearControlLost();
    if (Status s = device.startAcquisition(); !s) return s;
    last_frame_ns = nowNs();
    last_probe_ns = last_frame_ns;
    state = State::kStreaming;
    return Status::ok();
  }

  void stop() {
    cancelWorker();
    if (state != State::kStreaming) return;
    device.stopAcquisition();
    state = State::kConfigured;
    stream.recycleCompleted();
  }

  DequeueResult markDisconnected(const std::string& reason) {
    ++stats.disconnects;
    last_error =
        Status(Errc::kDisconnected, formatText("Aravis camera '%s' disconnected after %llu frames: %s%s", label(),
                                               static_cast<unsigned long long>(stats.frames), reason.c_str(),
                                               options.auto_reconnect ? "; reopening on a back-off" : ""));
    state = State::kDisconnected;
    return DequeueResult::kDisconnected;
  }

  // One blocking attempt to reopen, reconfigure and restart with the last granted config.
  bool reopenOnce(std::string* why) {
    closeCamera(false);
    StreamConfig cfg = config;
    const ConfigResult r = have_config ? configure(cfg) : ConfigResult{ConfigStatus::kInvalid, "never configured"};
    Status started = r.status == ConfigStatus::kInvalid ? Status(Errc::kDisconnected, r.message) : Status::ok();
    if (started) {
      reconnecting = true;
      started = start();
      reconnecting = false;
    }
    if (!started) {
      *why = started.message();
      closeCamera(false);
      state = State::kDisconnected;
      return false;
    }
    return true;
  }

  // Joins a finished worker; true if it brought the stream back.
  bool joinWorker() {
    const bool ok = worker.join();
    stats.reconnect_attempts = worker.attempts();
    if (!ok) return false;
    ++stats.reconnects;
    return true;
  }

  void cancelWorker() {
    if (!worker.active()) return;
    const bool ok = worker.cancel();
    stats.reconnect_attempts = worker.attempts();
    if (ok) ++stats.reconnects;
  }

  // Starts the reconnect worker for a lost camera, or waits for a running one until
  // deadline_ns. True when the camera is back (or was never lost).
  bool awaitReconnect(std::int64_t deadline_ns) {
    if (!worker.active() && state == State::kDisconnected) {
      if (!options.auto_reconnect || stream.borrowedCount() > 0) return false;
      worker.start([this](std::string* why) { return reopenOnce(why); }, options.reconnect_initial_ns,
                   options.reconnect_max_ns);
    }
    if (!worker.active()) return true;
    worker.waitUntil(deadline_ns);
    if (worker.running()) return false;
    if (!joinWorker()) {
      last_error = Status(Errc::kDisconnected, formatText("Aravis camera '%s' is disconnected; reopen failed: %s",
                                                          label(), worker.lastFailure().c_str()));
      return false;
    }
    return true;
  }

  DequeueResult dequeue(std::int64_t timeout_ns, FrameView* frame) {
    if (frame == nullptr) {
      last_error = Status(Errc::kInvalid, "dequeue() needs a FrameView to fill");
      return DequeueResult::kError;
    }
    const std::int64_t deadline = nowNs() + std::max<std::int64_t>(0, timeout_ns);
    if (!awaitReconnect(deadline)) return DequeueResult::kDisconnected;
    if (state != State::kStreaming) {
      last_error = Status(Errc::kInvalid, formatText("dequeue() on camera '%s' while not streaming", label()));
      return DequeueResult::kError;
    }
    std::int64_t now = nowNs();
    for (;;) {
      if (device.controlLost()) return markDisconnected("lost control of the camera (heartbeat failed)");
      // Short waits so a lost camera is noticed within the caller's timeout; past the deadline
      // the pop waits 0 and ends the call if nothing is there.
      const std::int64_t wait_ns = std::clamp<std::int64_t>(deadline - now, 0, 100'000'000);
      AravisStream::Popped popped;
      const AravisStream::Pop got = stream.pop(wait_ns, &popped);
      now = nowNs();
      switch (got) {
        case AravisStream::Pop::kFrame: deliver(popped, now, frame); return DequeueResult::kFrame;
        case AravisStream::Pop::kIncomplete: ++stats.incomplete; continue;
        case AravisStream::Pop::kForeign:
          last_error =
              Status(Errc::kIo, formatText("camera '%s' stream returned a buffer flyvo did not queue", label()));
          return DequeueResult::kError;
        case AravisStream::Pop::kNothing: break;
      }
      if (options.trigger == TriggerMode::kFreeRun && now - last_frame_ns >= options.stall_probe_ns &&
          now - last_probe_ns >= options.stall_probe_ns) {
        last_probe_ns = now;
        std::string why;
        if (!device.probe(&why)) return markDisconnected(why);
      }
      if (now >= deadline) {
        ++stats.timeouts;
        return DequeueResult::kTimeout;
      }
    }
  }

  void deliver(const AravisStream::Popped& popped, std::int64_t now, FrameView* frame) {
    last_frame_ns = now;
    if (!wide_ids && popped.frame_id > 0xFFFF) {
      // GigE Vision 2 extended ids (64 bit): no wrap to undo.
      wide_ids = true;
      sequence.setCounter(64, false);
    }
    const SequenceTracker::Step step = sequence.update(popped.frame_id);
    ++stats.frames;
    stats.dropped += step.dropped_before;
    FrameMeta& meta = frame->meta;
    meta = FrameMeta{};
    meta.t_received_ns = now;
    meta.t_ns = popped.t_system_ns > 0 ? std::min(now, realtimeToMonotonicNs(popped.t_system_ns)) : now;
    meta.sequence = step.sequence;
    meta.dropped_before = step.dropped_before;
    meta.exposure_us = device.exposureUs();
    meta.gain_db = device.gainDb();
    meta.buffer_index = popped.index;
    stream.fillFrame(popped.index, popped.data, frame);
  }

  void requeue(const FrameView& frame) {
    if (worker.active()) {
      last_error =
          Status(Errc::kInvalid, formatText("requeue() on camera '%s' while it reconnects: no frame is out", label()));
      return;
    }
    const int index = frame.meta.buffer_index;
    if (!stream.isBorrowed(index)) {
      last_error = Status(Errc::kInvalid,
                          formatText("requeue() of buffer %d on camera '%s', which is not dequeued", index, label()));
      return;
    }
    stream.giveBack(index, state != State::kDisconnected);  // a lost stream frees it at the reconnect
  }
};

AravisCamera::AravisCamera(AravisOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

AravisCamera::~AravisCamera() {
  impl_->cancelWorker();
  const bool alive = !impl_->device.controlLost() && impl_->state != Impl::State::kDisconnected;
  impl_->closeCamera(alive);
}

Status AravisCamera::open() { return impl_->open(); }
bool AravisCamera::isOpen() const { return impl_->device.isOpen(); }
std::vector<std::string> AravisCamera::pixelFormats() const {
  if (impl_->worker.active()) return {};  // the worker owns the camera
  return impl_->device.pixelFormats();
}
const std::string& AravisCamera::deviceId() const { return impl_->device.deviceId(); }
ConfigResult AravisCamera::configure(StreamConfig& config) {
  impl_->cancelWorker();
  return impl_->configure(config);
}
Status AravisCamera::start() {
  impl_->cancelWorker();
  Status s = impl_->start();
  if (!s) impl_->last_error = s;
  return s;
}
void AravisCamera::stop() { impl_->stop(); }
DequeueResult AravisCamera::dequeue(std::int64_t timeout_ns, FrameView* frame) {
  return impl_->dequeue(timeout_ns, frame);
}
void AravisCamera::requeue(const FrameView& frame) { impl_->requeue(frame); }
Status AravisCamera::lastError() const { return impl_->last_error; }

bool AravisCamera::streamThreadRealtime() const { return impl_->stream.threadRealtime(); }

Status AravisCamera::softwareTrigger() {
  if (impl_->worker.active() || impl_->state != Impl::State::kStreaming) {
    return Status(Errc::kInvalid, formatText("softwareTrigger() on camera '%s' while not streaming", impl_->label()));
  }
  return impl_->device.softwareTrigger();
}

const AravisStats& AravisCamera::stats() {
  impl_->stats.reconnect_attempts = impl_->worker.attempts();
  if (!impl_->worker.active()) impl_->stream.statistics(&impl_->stats.stream_failures, &impl_->stats.stream_underruns);
  return impl_->stats;
}

}  // namespace flyvo::hal
