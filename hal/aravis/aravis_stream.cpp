#include "aravis_stream.h"

#include <pthread.h>
#include <sched.h>

#include <algorithm>

#include "flyvo/hal/messages.h"
#include "flyvo/hal/pixel_convert.h"

// Aravis and GLib are not built with ThreadSanitizer: their hand-offs (GAsyncQueue, GThread,
// GCond) are invisible to it, so every buffer an Aravis thread fills and flyvo then reads looks
// like a race. Reports with a frame inside those libraries are suppressed; races between two
// flyvo frames are still reported. Defined here, in the backend every program that streams
// from Aravis links (flyvo, flyvo-capture, the tests), rather than in each program.
#if defined(__SANITIZE_THREAD__)
extern "C" void AnnotateBenignRaceSized(const char* file, int line, const volatile void* mem, unsigned long size,
                                        const char* description);
extern "C" const char* __tsan_default_suppressions() {
  return "race:libaravis-0.8.so.0\n"
         "race:libglib-2.0.so.0\n"
         "race:libgio-2.0.so.0\n"
         "race:libgobject-2.0.so.0\n";
}
#endif

namespace flyvo::hal {

namespace {

// The buffers' own memory: Aravis's stream thread fills it long (in TSan's history) before
// flyvo reads it, and in a busy program the write's stack is often lost, so no frame names the
// library and the suppressions above cannot match. The hand-off itself goes through GLib's
// queue, which TSan cannot see; only these bytes are exempt.
void exemptAravisFilledMemory([[maybe_unused]] const std::vector<std::uint8_t>& memory) {
#if defined(__SANITIZE_THREAD__)
  AnnotateBenignRaceSized(__FILE__, __LINE__, memory.data(), memory.size(), "filled by Aravis's stream thread");
#endif
}

}  // namespace

void AravisStream::onStream(void* self, ArvStreamCallbackType type, ArvBuffer* /*buffer*/) {
  if (type != ARV_STREAM_CALLBACK_TYPE_INIT) return;
  auto* stream = static_cast<AravisStream*>(self);
  if (stream->options_.stream_thread_priority <= 0) return;
  sched_param param{};
  param.sched_priority = std::clamp(stream->options_.stream_thread_priority, 1, 99);
  stream->thread_rt_.store(pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0);
}

Status AravisStream::create(const AravisDevice& device, const StreamConfig& cfg) {
  ArvCamera* camera = device.camera();
  GError* error = nullptr;
  arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
  g_clear_error(&error);
  const std::size_t payload = arv_camera_get_payload(camera, &error);
  if (error != nullptr || payload == 0) {
    return Status(Errc::kIo, formatText("cannot read PayloadSize of camera '%s': %s", device.label(),
                                        error != nullptr ? takeError(&error).c_str() : "zero"));
  }
  const int bytes_per_pixel = device.bytesPerPixel();
  const std::size_t needed = static_cast<std::size_t>(cfg.width) * static_cast<std::size_t>(cfg.height) *
                             static_cast<std::size_t>(bytes_per_pixel);
  if (payload < needed) {
    return Status(Errc::kInvalid, formatText("camera '%s' PayloadSize %zu < %dx%d x %d bytes", device.label(), payload,
                                             cfg.width, cfg.height, bytes_per_pixel));
  }
  stream_ = arv_camera_create_stream(camera, &AravisStream::onStream, this, &error);
  if (stream_ == nullptr) {
    return Status(Errc::kIo,
                  formatText("cannot create a stream from camera '%s': %s", device.label(), takeError(&error).c_str()));
  }
  if (device.isGigE()) {
    g_object_set(stream_, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 std::max(64 * 1024, options_.socket_buffer_bytes), "packet-resend", ARV_GV_STREAM_PACKET_RESEND_ALWAYS,
                 nullptr);
  }
  const bool convert = cfg.deliver_gray8 && bytes_per_pixel == 2;
  for (int i = 0; i < cfg.buffer_count; ++i) {
    Slot& s = slots_[static_cast<std::size_t>(i)];
    s.memory.resize(payload);
    exemptAravisFilledMemory(s.memory);
    s.buffer = arv_buffer_new_full(payload, s.memory.data(), reinterpret_cast<gpointer>(static_cast<std::intptr_t>(i)),
                                   nullptr);
    s.in_stream = false;
    s.with_user = false;
    if (convert) s.gray8.resize(cfg.width, cfg.height);
  }
  buffer_count_ = cfg.buffer_count;
  width_ = cfg.width;
  height_ = cfg.height;
  deliver_gray8_ = cfg.deliver_gray8;
  pixel_format_ = device.pixelFormat();
  bits_ = device.bits();
  bytes_per_pixel_ = bytes_per_pixel;
  return Status::ok();
}

void AravisStream::destroy() {
  if (stream_ != nullptr) {
    g_object_unref(stream_);  // also drops every buffer still queued in it
    stream_ = nullptr;
  }
  for (int i = 0; i < buffer_count_; ++i) {
    Slot& s = slots_[static_cast<std::size_t>(i)];
    if (s.buffer != nullptr && !s.in_stream) g_object_unref(s.buffer);
    s.buffer = nullptr;
    s.in_stream = false;
    s.with_user = false;
  }
  buffer_count_ = 0;
  with_user_count_ = 0;
}

void AravisStream::queueFree() {
  for (int i = 0; i < buffer_count_; ++i) {
    Slot& s = slots_[static_cast<std::size_t>(i)];
    if (s.in_stream || s.with_user) continue;
    s.in_stream = true;
    arv_stream_push_buffer(stream_, s.buffer);
  }
}

void AravisStream::recycleCompleted() {
  for (int i = 0; i < buffer_count_; ++i) {
    ArvBuffer* b = arv_stream_try_pop_buffer(stream_);
    if (b == nullptr) break;
    arv_stream_push_buffer(stream_, b);
  }
}

AravisStream::Pop AravisStream::pop(std::int64_t wait_ns, Popped* out) {
  ArvBuffer* b = arv_stream_timeout_pop_buffer(stream_, static_cast<guint64>(wait_ns / 1000));
  if (b == nullptr) return Pop::kNothing;
  const auto i = reinterpret_cast<std::intptr_t>(arv_buffer_get_user_data(b));
  if (i < 0 || i >= buffer_count_ || slots_[static_cast<std::size_t>(i)].buffer != b) return Pop::kForeign;
  Slot& slot = slots_[static_cast<std::size_t>(i)];
  slot.in_stream = false;
  size_t size = 0;
  const void* pixels =
      arv_buffer_get_status(b) == ARV_BUFFER_STATUS_SUCCESS ? arv_buffer_get_image_data(b, &size) : nullptr;
  const std::size_t needed =
      static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_) * static_cast<std::size_t>(bytes_per_pixel_);
  if (pixels == nullptr || size < needed || arv_buffer_get_image_width(b) != width_ ||
      arv_buffer_get_image_height(b) != height_ || arv_buffer_get_image_pixel_format(b) != pixel_format_) {
    // Missing packets, a timeout inside Aravis, or a frame of another shape: hand the buffer
    // back; the next good frame shows the gap in its frame id.
    slot.in_stream = true;
    arv_stream_push_buffer(stream_, b);
    return Pop::kIncomplete;
  }
  out->index = static_cast<int>(i);
  out->data = pixels;
  out->frame_id = arv_buffer_get_frame_id(b);
  // Aravis stamps the buffer with the wall clock when its first packet arrives (GigE) or when
  // it is filled (fake); the stamp travels inside the buffer, so no race with the stream thread.
  out->t_system_ns = static_cast<std::int64_t>(arv_buffer_get_system_timestamp(b));
  slot.with_user = true;
  ++with_user_count_;
  return Pop::kFrame;
}

void AravisStream::fillFrame(int index, const void* data, FrameView* frame) {
  frame->gray8 = {};
  frame->gray16 = {};
  if (bytes_per_pixel_ == 1) {
    frame->gray8 = {static_cast<const std::uint8_t*>(data), width_, height_, width_};
    return;
  }
  const auto* p16 = static_cast<const std::uint16_t*>(data);
  frame->gray16 = {p16, width_, height_, width_};
  if (deliver_gray8_) {
    Image8& gray8 = slots_[static_cast<std::size_t>(index)].gray8;
    gray16ToGray8(p16, width_, width_, height_, bits_, gray8.data(), width_);
    frame->gray8 = gray8.view().asConst();
  }
}

bool AravisStream::isBorrowed(int index) const {
  return index >= 0 && index < buffer_count_ && slots_[static_cast<std::size_t>(index)].with_user;
}

void AravisStream::giveBack(int index, bool queue) {
  Slot& slot = slots_[static_cast<std::size_t>(index)];
  slot.with_user = false;
  --with_user_count_;
  if (!queue || stream_ == nullptr) return;
  slot.in_stream = true;
  arv_stream_push_buffer(stream_, slot.buffer);
}

void AravisStream::statistics(std::uint64_t* failures, std::uint64_t* underruns) const {
  if (stream_ == nullptr) return;
  guint64 completed = 0, f = 0, u = 0;
  arv_stream_get_statistics(stream_, &completed, &f, &u);
  *failures = f;
  *underruns = u;
}

}  // namespace flyvo::hal
