#include "flyvo/hal/aravis/aravis_camera.h"

#include <arv.h>
#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <thread>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <vector>

#include "flyvo/core/clock.h"
#include "flyvo/core/image.h"
#include "flyvo/hal/backoff.h"
#include "flyvo/hal/pixel_convert.h"
#include "flyvo/hal/sequence_tracker.h"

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

// The buffers' own memory: Aravis's stream thread fills it long (in TSan's history) before
// flyvo reads it, and in a busy program the write's stack is often lost, so no frame names the
// library and the suppressions above cannot match. The hand-off itself goes through GLib's
// queue, which TSan cannot see; only these bytes are exempt.
inline void exemptAravisFilledMemory([[maybe_unused]] const std::vector<std::uint8_t>& memory) {
#if defined(__SANITIZE_THREAD__)
  AnnotateBenignRaceSized(__FILE__, __LINE__, memory.data(), memory.size(), "filled by Aravis's stream thread");
#endif
}

namespace {

std::string strf(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string strf(const char* fmt, ...) {
  char buf[768];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

// Takes the message out of a GError and frees it.
std::string takeError(GError** error) {
  if (error == nullptr || *error == nullptr) return "unknown error";
  std::string message = (*error)->message != nullptr ? (*error)->message : "unknown error";
  g_clear_error(error);
  return message;
}

void appendNote(std::string* notes, const std::string& note) {
  if (!notes->empty()) *notes += "; ";
  *notes += note;
}

struct MonoFormat {
  const char* name;
  int bits;
  int bytes_per_pixel;
};
constexpr MonoFormat kMonoFormats[] = {{"Mono8", 8, 1}, {"Mono16", 16, 2}, {"Mono12", 12, 2}, {"Mono10", 10, 2}};

const char* triggerName(TriggerMode mode) {
  switch (mode) {
    case TriggerMode::kFreeRun: return "free-run";
    case TriggerMode::kSoftware: return "Software";
    case TriggerMode::kLine0: return "Line0";
  }
  return "?";
}

}  // namespace

struct AravisCamera::Impl {
  enum class State { kClosed, kOpen, kConfigured, kStreaming, kDisconnected };

  struct Slot {
    std::vector<std::uint8_t> memory;  // the pixels; Aravis writes into it (preallocated buffer)
    ArvBuffer* buffer = nullptr;       // reference held by the stream while queued, by us otherwise
    bool in_stream = false;
    bool with_user = false;
    Image8 gray8;
  };

  explicit Impl(AravisOptions o)
      : options(std::move(o)) {
    updateLabel();
  }

  AravisOptions options;
  ArvCamera* camera = nullptr;  // owned reference
  ArvDevice* device = nullptr;  // borrowed from camera
  gulong control_lost_handler = 0;
  ArvStream* stream = nullptr;  // owned reference
  bool is_gv = false;
  std::string device_id;
  std::atomic<bool> control_lost{false};
  State state = State::kClosed;

  StreamConfig config;
  bool have_config = false;
  std::string pixel_format_name;
  ArvPixelFormat pixel_format = 0;
  int bits = 8;
  int bytes_per_pixel = 1;
  std::size_t payload = 0;
  float exposure_us = -1.0f;
  float gain_db = -1.0f;

  std::array<Slot, kMaxBuffers> slots;
  int buffer_count = 0;
  int with_user_count = 0;

  SequenceTracker sequence{16, true};
  bool wide_ids = false;
  bool reconnecting = false;
  AravisStats stats;
  Status last_error;
  std::int64_t last_frame_ns = 0;
  std::int64_t last_probe_ns = 0;

  // Reopening a GigE camera blocks for seconds (discovery, GVCP retries, giving up control of
  // the dead one), so it runs on a worker thread while dequeue() keeps honouring its timeout.
  // While the worker runs it owns camera, stream, slots and state; the caller's thread only
  // looks at the atomics, and takes everything back at join().
  std::thread reconnect_thread;
  std::atomic<bool> reconnect_running{false};
  std::atomic<bool> reconnect_cancel{false};
  std::atomic<bool> reconnect_ok{false};
  std::atomic<std::uint64_t> reconnect_attempts{0};
  std::string reconnect_why;  // last failure, written by the worker, read after join()

  std::atomic<bool> stream_thread_rt{false};

  static void onStream(void* self, ArvStreamCallbackType type, ArvBuffer* /*buffer*/) {
    if (type != ARV_STREAM_CALLBACK_TYPE_INIT) return;
    auto* impl = static_cast<Impl*>(self);
    if (impl->options.stream_thread_priority <= 0) return;
    sched_param param{};
    param.sched_priority = std::clamp(impl->options.stream_thread_priority, 1, 99);
    impl->stream_thread_rt.store(pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0);
  }

  std::string label_text;
  const char* label() const { return label_text.c_str(); }
  void updateLabel() {
    const std::string wanted = options.in_process_fake ? "in-process fake" : options.device.empty() ? "first found" : options.device;
    label_text = device_id.empty() || device_id == wanted ? wanted : wanted + " (DeviceID " + device_id + ")";
  }

  static void onControlLost(ArvDevice* /*device*/, gpointer self) {
    static_cast<Impl*>(self)->control_lost.store(true, std::memory_order_release);
  }

  Status open() {
    if (camera != nullptr) return Status::ok();
    GError* error = nullptr;
    if (options.in_process_fake) {
      ArvDevice* fake = arv_fake_device_new("FLYVO-FAKE-0", &error);
      if (fake == nullptr) return Status(Errc::kIo, "cannot create the Aravis fake device: " + takeError(&error));
      camera = arv_camera_new_with_device(fake, &error);
      g_object_unref(fake);  // the camera keeps its own reference
    } else {
      camera = arv_camera_new(options.device.empty() ? nullptr : options.device.c_str(), &error);
    }
    if (camera == nullptr) {
      return Status(Errc::kNotFound, strf("no Aravis camera matching '%s': %s",
                                          options.device.empty() ? "(first found)" : options.device.c_str(),
                                          takeError(&error).c_str()));
    }
    device = arv_camera_get_device(camera);
    is_gv = arv_camera_is_gv_device(camera);
    if (const char* id = arv_camera_get_device_id(camera, &error); id != nullptr) {
      device_id = id;
    } else {
      g_clear_error(&error);
      device_id.clear();
    }
    updateLabel();
    if (is_gv) {
      // As root, Aravis would pick an AF_PACKET socket, which sees nothing on loopback or in
      // a namespace; the plain UDP socket works everywhere.
      arv_camera_gv_set_stream_options(camera, options.use_packet_socket ? ARV_GV_STREAM_OPTION_NONE
                                                                         : ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
      if (options.packet_size > 0) {
        arv_camera_gv_set_packet_size(camera, options.packet_size, &error);
        if (error != nullptr) {
          const std::string why = takeError(&error);
          closeCamera(true);
          return Status(Errc::kInvalid, strf("camera '%s' refused packet size %d: %s", label(), options.packet_size, why.c_str()));
        }
      }
    }
    control_lost.store(false);
    control_lost_handler = g_signal_connect(device, "control-lost", G_CALLBACK(&Impl::onControlLost), this);
    if (state != State::kDisconnected) state = State::kOpen;
    return Status::ok();
  }

  void closeCamera(bool alive) {
    destroyStream(alive);
    if (camera != nullptr) {
      if (control_lost_handler != 0) g_signal_handler_disconnect(device, control_lost_handler);
      control_lost_handler = 0;
      // Dropping the last reference releases the control privilege; a leaked reference would
      // lock every later client out of the camera.
      g_object_unref(camera);
    }
    camera = nullptr;
    device = nullptr;
    if (state != State::kDisconnected) state = State::kClosed;
  }

  void destroyStream(bool alive) {
    if (stream != nullptr) {
      if (alive && state == State::kStreaming) {
        GError* error = nullptr;
        arv_camera_stop_acquisition(camera, &error);
        g_clear_error(&error);
      }
      g_object_unref(stream);  // also drops every buffer still queued in it
      stream = nullptr;
    }
    for (int i = 0; i < buffer_count; ++i) {
      Slot& s = slots[static_cast<std::size_t>(i)];
      if (s.buffer != nullptr && !s.in_stream) g_object_unref(s.buffer);
      s.buffer = nullptr;
      s.in_stream = false;
      s.with_user = false;
    }
    buffer_count = 0;
    with_user_count = 0;
  }

  std::vector<std::string> pixelFormats() const {
    std::vector<std::string> names;
    if (camera == nullptr) return names;
    guint n = 0;
    GError* error = nullptr;
    const char** list = arv_camera_dup_available_pixel_formats_as_strings(camera, &n, &error);
    g_clear_error(&error);
    for (guint i = 0; list != nullptr && i < n; ++i) names.emplace_back(list[i]);
    g_free(list);
    return names;
  }

  ConfigResult configure(StreamConfig& cfg) {
    if (state == State::kStreaming) {
      return {ConfigStatus::kInvalid, strf("configure() while camera '%s' is streaming; call stop() first", label())};
    }
    if (with_user_count > 0) {
      return {ConfigStatus::kInvalid, strf("%d frame(s) from '%s' are still borrowed; requeue them before configure()",
                                           with_user_count, label())};
    }
    if (cfg.width <= 0 || cfg.height <= 0) {
      return {ConfigStatus::kInvalid, strf("stream size must be positive, got %dx%d", cfg.width, cfg.height)};
    }
    std::string adjusted;
    if (cfg.buffer_count < kMinBuffers || cfg.buffer_count > kMaxBuffers) {
      const int wanted = cfg.buffer_count;
      cfg.buffer_count = std::clamp(cfg.buffer_count, kMinBuffers, kMaxBuffers);
      appendNote(&adjusted, strf("buffer_count %d -> %d (Aravis backend uses %d..%d)", wanted, cfg.buffer_count,
                                 kMinBuffers, kMaxBuffers));
    }
    if (Status s = open(); !s) return {ConfigStatus::kInvalid, s.toString()};
    destroyStream(true);
    state = State::kOpen;

    if (Status s = setPixelFormat(cfg, &adjusted); !s) return {ConfigStatus::kInvalid, s.toString()};
    if (Status s = setRegion(cfg, &adjusted); !s) return {ConfigStatus::kInvalid, s.toString()};
    if (Status s = setTrigger(); !s) return {ConfigStatus::kInvalid, s.toString()};
    setFrameRate(cfg, &adjusted);
    setExposure(cfg, &adjusted);
    setGain(cfg, &adjusted);
    if (Status s = createStream(cfg); !s) {
      destroyStream(true);
      return {ConfigStatus::kInvalid, s.toString()};
    }
    config = cfg;
    have_config = true;
    state = State::kConfigured;
    if (adjusted.empty()) return {ConfigStatus::kValid, ""};
    return {ConfigStatus::kAdjusted, adjusted};
  }

  Status setPixelFormat(StreamConfig& cfg, std::string* adjusted) {
    const std::vector<std::string> offered = pixelFormats();
    std::string offered_text;
    for (const auto& f : offered) offered_text += (offered_text.empty() ? "" : ", ") + f;
    auto has = [&](const char* name) { return std::find(offered.begin(), offered.end(), name) != offered.end(); };
    const MonoFormat* chosen = nullptr;
    if (cfg.format == PixelFormat::kGray8 && has("Mono8")) chosen = &kMonoFormats[0];
    if (cfg.format == PixelFormat::kGray16) {
      for (int i = 1; i < 4 && chosen == nullptr; ++i) {
        if (has(kMonoFormats[i].name)) chosen = &kMonoFormats[i];
      }
    }
    if (chosen == nullptr) {
      for (const auto& f : kMonoFormats) {
        if (has(f.name)) {
          chosen = &f;
          break;
        }
      }
      if (chosen == nullptr) {
        return Status(Errc::kUnsupported, strf("camera '%s' offers no mono pixel format (offered: %s; handled: Mono8, "
                                               "Mono10, Mono12, Mono16)",
                                               label(), offered_text.empty() ? "none" : offered_text.c_str()));
      }
      appendNote(adjusted, strf("format %s not offered by camera '%s' (offered: %s); using %s",
                                pixelFormatName(cfg.format), label(), offered_text.c_str(), chosen->name));
    }
    GError* error = nullptr;
    arv_camera_set_pixel_format_from_string(camera, chosen->name, &error);
    if (error != nullptr) {
      return Status(Errc::kIo, strf("camera '%s' refused PixelFormat %s: %s", label(), chosen->name, takeError(&error).c_str()));
    }
    pixel_format = arv_camera_get_pixel_format(camera, &error);
    g_clear_error(&error);
    pixel_format_name = chosen->name;
    bits = chosen->bits;
    bytes_per_pixel = chosen->bytes_per_pixel;
    cfg.format = bits == 8 ? PixelFormat::kGray8 : PixelFormat::kGray16;
    return Status::ok();
  }

  Status setRegion(StreamConfig& cfg, std::string* adjusted) {
    GError* error = nullptr;
    gint sensor_w = 0, sensor_h = 0;
    arv_camera_get_sensor_size(camera, &sensor_w, &sensor_h, &error);
    g_clear_error(&error);
    gint wmin = 1, wmax = sensor_w, hmin = 1, hmax = sensor_h;
    arv_camera_get_width_bounds(camera, &wmin, &wmax, &error);
    g_clear_error(&error);
    arv_camera_get_height_bounds(camera, &hmin, &hmax, &error);
    g_clear_error(&error);
    const gint winc = std::max(1, arv_camera_get_width_increment(camera, &error));
    g_clear_error(&error);
    const gint hinc = std::max(1, arv_camera_get_height_increment(camera, &error));
    g_clear_error(&error);
    if (sensor_w <= 0) sensor_w = wmax;
    if (sensor_h <= 0) sensor_h = hmax;

    const int x = std::clamp(options.offset_x, 0, std::max(0, sensor_w - wmin));
    const int y = std::clamp(options.offset_y, 0, std::max(0, sensor_h - hmin));
    int w = std::clamp(cfg.width, wmin, std::max(wmin, std::min(wmax, sensor_w - x)));
    int h = std::clamp(cfg.height, hmin, std::max(hmin, std::min(hmax, sensor_h - y)));
    w -= (w - wmin) % winc;
    h -= (h - hmin) % hinc;
    arv_camera_set_region(camera, x, y, w, h, &error);
    if (error != nullptr) {
      return Status(Errc::kInvalid, strf("camera '%s' refused ROI %dx%d+%d+%d: %s", label(), w, h, x, y, takeError(&error).c_str()));
    }
    gint gx = 0, gy = 0, gw = 0, gh = 0;
    arv_camera_get_region(camera, &gx, &gy, &gw, &gh, &error);
    if (error != nullptr) return Status(Errc::kIo, strf("cannot read ROI of camera '%s': %s", label(), takeError(&error).c_str()));
    if (gw != cfg.width || gh != cfg.height || gx != options.offset_x || gy != options.offset_y) {
      appendNote(adjusted, strf("ROI %dx%d+%d+%d -> %dx%d+%d+%d (sensor %dx%d)", cfg.width, cfg.height, options.offset_x,
                                options.offset_y, gw, gh, gx, gy, sensor_w, sensor_h));
    }
    cfg.width = gw;
    cfg.height = gh;
    return Status::ok();
  }

  Status setTrigger() {
    GError* error = nullptr;
    if (options.trigger == TriggerMode::kFreeRun) {
      arv_camera_clear_triggers(camera, &error);
      g_clear_error(&error);  // a camera without trigger features is free running anyway
      return Status::ok();
    }
    arv_camera_set_trigger(camera, triggerName(options.trigger), &error);
    if (error != nullptr) {
      return Status(Errc::kUnsupported, strf("camera '%s' cannot trigger from %s: %s", label(),
                                             triggerName(options.trigger), takeError(&error).c_str()));
    }
    return Status::ok();
  }

  void setFrameRate(StreamConfig& cfg, std::string* adjusted) {
    GError* error = nullptr;
    if (options.trigger != TriggerMode::kFreeRun || cfg.fps <= 0.0) return;
    const bool available = arv_camera_is_frame_rate_available(camera, &error);
    g_clear_error(&error);
    if (!available) {
      appendNote(adjusted, strf("camera '%s' has no frame-rate control; %.3g Hz not applied", label(), cfg.fps));
      cfg.fps = 0.0;
      return;
    }
    double lo = 0.0, hi = 0.0;
    arv_camera_get_frame_rate_bounds(camera, &lo, &hi, &error);
    g_clear_error(&error);
    const double wanted = hi > lo ? std::clamp(cfg.fps, lo, hi) : cfg.fps;
    arv_camera_set_frame_rate(camera, wanted, &error);
    if (error != nullptr) {
      appendNote(adjusted, strf("setting %.3g Hz failed: %s", cfg.fps, takeError(&error).c_str()));
    }
    const double granted = arv_camera_get_frame_rate(camera, &error);
    g_clear_error(&error);
    if (std::abs(granted - cfg.fps) > 1e-3 * cfg.fps) {
      appendNote(adjusted, strf("frame rate %.3f Hz -> %.3f Hz", cfg.fps, granted));
    }
    cfg.fps = granted;
  }

  void setExposure(StreamConfig& cfg, std::string* adjusted) {
    GError* error = nullptr;
    const bool available = arv_camera_is_exposure_time_available(camera, &error);
    g_clear_error(&error);
    exposure_us = -1.0f;
    if (!available) {
      if (cfg.exposure_us > 0.0) {
        appendNote(adjusted, strf("camera '%s' has no exposure control; exposure left as is", label()));
        cfg.exposure_us = 0.0;
      }
      return;
    }
    if (cfg.exposure_us > 0.0) {
      if (arv_camera_is_exposure_auto_available(camera, &error)) {
        arv_camera_set_exposure_time_auto(camera, ARV_AUTO_OFF, &error);
      }
      g_clear_error(&error);
      double lo = 0.0, hi = 0.0;
      arv_camera_get_exposure_time_bounds(camera, &lo, &hi, &error);
      g_clear_error(&error);
      const double wanted = hi > lo ? std::clamp(cfg.exposure_us, lo, hi) : cfg.exposure_us;
      arv_camera_set_exposure_time(camera, wanted, &error);
      if (error != nullptr) appendNote(adjusted, "setting exposure failed: " + takeError(&error));
      const double granted = arv_camera_get_exposure_time(camera, &error);
      g_clear_error(&error);
      if (std::abs(granted - cfg.exposure_us) > 0.01 * cfg.exposure_us) {
        appendNote(adjusted, strf("exposure %.0f us -> %.0f us", cfg.exposure_us, granted));
      }
      cfg.exposure_us = granted;
    }
    exposure_us = static_cast<float>(arv_camera_get_exposure_time(camera, &error));
    g_clear_error(&error);
  }

  void setGain(StreamConfig& cfg, std::string* adjusted) {
    GError* error = nullptr;
    gain_db = -1.0f;
    const bool available = arv_camera_is_gain_available(camera, &error);
    g_clear_error(&error);
    if (!available) {
      if (cfg.gain_db >= 0.0) {
        appendNote(adjusted, strf("camera '%s' has no gain control; gain left as is", label()));
        cfg.gain_db = -1.0;
      }
      return;
    }
    // SFNC's Gain is in dB; older cameras (and Aravis's fake) only have GainRaw in device units.
    const bool in_db = arv_camera_is_feature_available(camera, "Gain", &error);
    g_clear_error(&error);
    if (cfg.gain_db >= 0.0) {
      if (arv_camera_is_gain_auto_available(camera, &error)) arv_camera_set_gain_auto(camera, ARV_AUTO_OFF, &error);
      g_clear_error(&error);
      double lo = 0.0, hi = 0.0;
      arv_camera_get_gain_bounds(camera, &lo, &hi, &error);
      g_clear_error(&error);
      const double wanted = hi > lo ? std::clamp(cfg.gain_db, lo, hi) : cfg.gain_db;
      arv_camera_set_gain(camera, wanted, &error);
      if (error != nullptr) appendNote(adjusted, "setting gain failed: " + takeError(&error));
      const double granted = arv_camera_get_gain(camera, &error);
      g_clear_error(&error);
      if (!in_db) appendNote(adjusted, "camera has only GainRaw: gain_db was written in device units");
      if (std::abs(granted - cfg.gain_db) > 0.01) {
        appendNote(adjusted, strf("gain %.2f -> %.2f", cfg.gain_db, granted));
      }
      cfg.gain_db = granted;
    }
    if (in_db) gain_db = static_cast<float>(arv_camera_get_gain(camera, &error));
    g_clear_error(&error);
  }

  Status createStream(const StreamConfig& cfg) {
    GError* error = nullptr;
    arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
    g_clear_error(&error);
    payload = arv_camera_get_payload(camera, &error);
    if (error != nullptr || payload == 0) {
      return Status(Errc::kIo, strf("cannot read PayloadSize of camera '%s': %s", label(),
                                    error != nullptr ? takeError(&error).c_str() : "zero"));
    }
    const std::size_t needed = static_cast<std::size_t>(cfg.width) * static_cast<std::size_t>(cfg.height) *
                               static_cast<std::size_t>(bytes_per_pixel);
    if (payload < needed) {
      return Status(Errc::kInvalid, strf("camera '%s' PayloadSize %zu < %dx%d x %d bytes", label(), payload, cfg.width,
                                         cfg.height, bytes_per_pixel));
    }
    stream = arv_camera_create_stream(camera, &Impl::onStream, this, &error);
    if (stream == nullptr) {
      return Status(Errc::kIo, strf("cannot create a stream from camera '%s': %s", label(), takeError(&error).c_str()));
    }
    if (is_gv) {
      g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                   std::max(64 * 1024, options.socket_buffer_bytes), "packet-resend", ARV_GV_STREAM_PACKET_RESEND_ALWAYS,
                   nullptr);
    }
    const bool convert = cfg.deliver_gray8 && bytes_per_pixel == 2;
    for (int i = 0; i < cfg.buffer_count; ++i) {
      Slot& s = slots[static_cast<std::size_t>(i)];
      s.memory.resize(payload);
      exemptAravisFilledMemory(s.memory);
      s.buffer = arv_buffer_new_full(payload, s.memory.data(), reinterpret_cast<gpointer>(static_cast<std::intptr_t>(i)), nullptr);
      s.in_stream = false;
      s.with_user = false;
      if (convert) s.gray8.resize(cfg.width, cfg.height);
    }
    buffer_count = cfg.buffer_count;
    return Status::ok();
  }

  Status start() {
    if (state == State::kStreaming) return Status::ok();
    if (state == State::kDisconnected) {
      std::string why;
      reconnect_attempts.fetch_add(1);
      if (reopenOnce(&why)) {
        ++stats.reconnects;
        return Status::ok();
      }
      return Status(Errc::kDisconnected, strf("Aravis camera '%s' is disconnected; reopen failed: %s", label(), why.c_str()));
    }
    if (state != State::kConfigured) {
      return Status(Errc::kInvalid, strf("start() on camera '%s' before a successful configure()", label()));
    }
    for (int i = 0; i < buffer_count; ++i) {
      Slot& s = slots[static_cast<std::size_t>(i)];
      if (s.in_stream || s.with_user) continue;
      s.in_stream = true;
      arv_stream_push_buffer(stream, s.buffer);
    }
    if (reconnecting) {
      sequence.rebase();
    } else {
      sequence.setCounter(16, true);
      wide_ids = false;
    }
    control_lost.store(false);
    GError* error = nullptr;
    arv_camera_start_acquisition(camera, &error);
    if (error != nullptr) {
      return Status(Errc::kIo, strf("AcquisitionStart on camera '%s' failed: %s", label(), takeError(&error).c_str()));
    }
    last_frame_ns = nowNs();
    last_probe_ns = last_frame_ns;
    state = State::kStreaming;
    return Status::ok();
  }

  void stop() {
    cancelWorker();
    if (state != State::kStreaming) return;
    GError* error = nullptr;
    arv_camera_stop_acquisition(camera, &error);
    g_clear_error(&error);
    state = State::kConfigured;
    // Frames that completed before the stop are stale: put them back among the free buffers.
    for (int i = 0; i < buffer_count; ++i) {
      ArvBuffer* b = arv_stream_try_pop_buffer(stream);
      if (b == nullptr) break;
      arv_stream_push_buffer(stream, b);
    }
  }

  DequeueResult markDisconnected(const std::string& reason) {
    ++stats.disconnects;
    last_error = Status(Errc::kDisconnected,
                        strf("Aravis camera '%s' disconnected after %llu frames: %s%s", label(),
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

  void reconnectLoop() {
    Backoff local(options.reconnect_initial_ns, options.reconnect_max_ns);
    local.failed(nowNs());
    while (!reconnect_cancel.load(std::memory_order_acquire)) {
      const std::int64_t now = nowNs();
      if (!local.due(now)) {
        sleepForNs(std::min<std::int64_t>(10'000'000, local.nextAttemptNs() - now));
        continue;
      }
      reconnect_attempts.fetch_add(1, std::memory_order_relaxed);
      if (reopenOnce(&reconnect_why)) {
        reconnect_ok.store(true, std::memory_order_release);
        break;
      }
      local.failed(nowNs());
    }
    reconnect_running.store(false, std::memory_order_release);
  }

  void startWorker() {
    reconnect_cancel.store(false);
    reconnect_ok.store(false);
    reconnect_running.store(true);
    reconnect_thread = std::thread(&Impl::reconnectLoop, this);
  }

  // Joins a finished worker; true if it brought the stream back.
  bool joinWorker() {
    reconnect_thread.join();
    stats.reconnect_attempts = reconnect_attempts.load();
    if (!reconnect_ok.load()) return false;
    ++stats.reconnects;
    return true;
  }

  void cancelWorker() {
    if (!reconnect_thread.joinable()) return;
    reconnect_cancel.store(true, std::memory_order_release);
    joinWorker();
  }

  // A register read that goes to the camera (bootstrap register 0, no GenICam cache).
  bool probe(std::string* why) {
    guint32 value = 0;
    GError* error = nullptr;
    if (arv_device_read_register(device, 0, &value, &error)) return true;
    *why = "no frames and no answer to a register read: " + takeError(&error);
    return false;
  }

  DequeueResult dequeue(std::int64_t timeout_ns, FrameView* frame) {
    if (frame == nullptr) {
      last_error = Status(Errc::kInvalid, "dequeue() needs a FrameView to fill");
      return DequeueResult::kError;
    }
    std::int64_t now = nowNs();
    const std::int64_t deadline = now + std::max<std::int64_t>(0, timeout_ns);
    if (!reconnect_thread.joinable() && state == State::kDisconnected) {
      if (!options.auto_reconnect || with_user_count > 0) return DequeueResult::kDisconnected;
      startWorker();
    }
    if (reconnect_thread.joinable()) {
      while (reconnect_running.load(std::memory_order_acquire) && now < deadline) {
        sleepForNs(std::min<std::int64_t>(5'000'000, deadline - now));
        now = nowNs();
      }
      if (reconnect_running.load(std::memory_order_acquire)) return DequeueResult::kDisconnected;
      if (!joinWorker()) {
        last_error = Status(Errc::kDisconnected, strf("Aravis camera '%s' is disconnected; reopen failed: %s", label(),
                                                      reconnect_why.c_str()));
        return DequeueResult::kDisconnected;
      }
    }
    if (state != State::kStreaming) {
      last_error = Status(Errc::kInvalid, strf("dequeue() on camera '%s' while not streaming", label()));
      return DequeueResult::kError;
    }
    for (;;) {
      if (control_lost.load(std::memory_order_acquire)) {
        return markDisconnected("lost control of the camera (heartbeat failed)");
      }
      // Short waits so a lost camera is noticed within the caller's timeout.
      const std::int64_t wait_ns = std::clamp<std::int64_t>(deadline - now, 0, 100'000'000);
      ArvBuffer* b = arv_stream_timeout_pop_buffer(stream, static_cast<guint64>(wait_ns / 1000));
      now = nowNs();
      if (b == nullptr) {
        if (options.trigger == TriggerMode::kFreeRun && now - last_frame_ns >= options.stall_probe_ns &&
            now - last_probe_ns >= options.stall_probe_ns) {
          last_probe_ns = now;
          std::string why;
          if (!probe(&why)) return markDisconnected(why);
        }
        if (now >= deadline) {
          ++stats.timeouts;
          return DequeueResult::kTimeout;
        }
        continue;
      }
      const auto index = reinterpret_cast<std::intptr_t>(arv_buffer_get_user_data(b));
      if (index < 0 || index >= buffer_count || slots[static_cast<std::size_t>(index)].buffer != b) {
        last_error = Status(Errc::kIo, strf("camera '%s' stream returned a buffer flyvo did not queue", label()));
        return DequeueResult::kError;
      }
      Slot& slot = slots[static_cast<std::size_t>(index)];
      slot.in_stream = false;
      size_t size = 0;
      const void* data = arv_buffer_get_status(b) == ARV_BUFFER_STATUS_SUCCESS ? arv_buffer_get_image_data(b, &size) : nullptr;
      const std::size_t needed = static_cast<std::size_t>(config.width) * static_cast<std::size_t>(config.height) *
                                 static_cast<std::size_t>(bytes_per_pixel);
      if (data == nullptr || size < needed || arv_buffer_get_image_width(b) != config.width ||
          arv_buffer_get_image_height(b) != config.height || arv_buffer_get_image_pixel_format(b) != pixel_format) {
        // Missing packets, a timeout inside Aravis, or a frame of another shape: hand the
        // buffer back; the next good frame shows the gap in its frame id.
        ++stats.incomplete;
        slot.in_stream = true;
        arv_stream_push_buffer(stream, b);
        continue;  // past the deadline the next pop waits 0 and ends the call if nothing is there
      }
      last_frame_ns = now;
      const std::uint64_t frame_id = arv_buffer_get_frame_id(b);
      if (!wide_ids && frame_id > 0xFFFF) {
        // GigE Vision 2 extended ids (64 bit): no wrap to undo.
        wide_ids = true;
        sequence.setCounter(64, false);
      }
      const SequenceTracker::Step step = sequence.update(frame_id);
      ++stats.frames;
      stats.dropped += step.dropped_before;

      FrameMeta& meta = frame->meta;
      meta = FrameMeta{};
      meta.t_received_ns = now;
      // Aravis stamps the buffer with the wall clock when its first packet arrives (GigE) or
      // when it is filled (fake); the stamp travels inside the buffer, so no race with the
      // stream thread.
      const auto t_system = static_cast<std::int64_t>(arv_buffer_get_system_timestamp(b));
      meta.t_ns = t_system > 0 ? std::min(now, realtimeToMonotonicNs(t_system)) : now;
      meta.sequence = step.sequence;
      meta.dropped_before = step.dropped_before;
      meta.exposure_us = exposure_us;
      meta.gain_db = gain_db;
      meta.buffer_index = static_cast<int>(index);
      frame->gray8 = {};
      frame->gray16 = {};
      if (bytes_per_pixel == 1) {
        frame->gray8 = {static_cast<const std::uint8_t*>(data), config.width, config.height, config.width};
      } else {
        const auto* p16 = static_cast<const std::uint16_t*>(data);
        frame->gray16 = {p16, config.width, config.height, config.width};
        if (config.deliver_gray8) {
          gray16ToGray8(p16, config.width, config.width, config.height, bits, slot.gray8.data(), config.width);
          frame->gray8 = slot.gray8.view().asConst();
        }
      }
      slot.with_user = true;
      ++with_user_count;
      return DequeueResult::kFrame;
    }
  }

  void requeue(const FrameView& frame) {
    if (reconnect_thread.joinable()) {
      last_error = Status(Errc::kInvalid, strf("requeue() on camera '%s' while it reconnects: no frame is out", label()));
      return;
    }
    const int index = frame.meta.buffer_index;
    if (index < 0 || index >= buffer_count || !slots[static_cast<std::size_t>(index)].with_user) {
      last_error = Status(Errc::kInvalid, strf("requeue() of buffer %d on camera '%s', which is not dequeued", index, label()));
      return;
    }
    Slot& slot = slots[static_cast<std::size_t>(index)];
    slot.with_user = false;
    --with_user_count;
    if (stream == nullptr || state == State::kDisconnected) return;  // freed at the reconnect
    slot.in_stream = true;
    arv_stream_push_buffer(stream, slot.buffer);
  }
};

AravisCamera::AravisCamera(AravisOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

AravisCamera::~AravisCamera() {
  impl_->cancelWorker();
  const bool alive = !impl_->control_lost.load() && impl_->state != Impl::State::kDisconnected;
  impl_->closeCamera(alive);
}

Result<std::vector<AravisDeviceInfo>> AravisCamera::listDevices() {
  arv_update_device_list();
  std::vector<AravisDeviceInfo> devices;
  const unsigned n = arv_get_n_devices();
  auto text = [](const char* s) { return std::string(s != nullptr ? s : ""); };
  for (unsigned i = 0; i < n; ++i) {
    AravisDeviceInfo info;
    info.id = text(arv_get_device_id(i));
    info.vendor = text(arv_get_device_vendor(i));
    info.model = text(arv_get_device_model(i));
    info.serial = text(arv_get_device_serial_nbr(i));
    info.address = text(arv_get_device_address(i));
    info.protocol = text(arv_get_device_protocol(i));
    devices.push_back(std::move(info));
  }
  return devices;
}

Status AravisCamera::open() { return impl_->open(); }
bool AravisCamera::isOpen() const { return impl_->camera != nullptr; }
std::vector<std::string> AravisCamera::pixelFormats() const {
  if (impl_->reconnect_thread.joinable()) return {};  // the worker owns the camera
  return impl_->pixelFormats();
}
const std::string& AravisCamera::deviceId() const { return impl_->device_id; }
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
DequeueResult AravisCamera::dequeue(std::int64_t timeout_ns, FrameView* frame) { return impl_->dequeue(timeout_ns, frame); }
void AravisCamera::requeue(const FrameView& frame) { impl_->requeue(frame); }
Status AravisCamera::lastError() const { return impl_->last_error; }

bool AravisCamera::streamThreadRealtime() const { return impl_->stream_thread_rt.load(); }

Status AravisCamera::softwareTrigger() {
  if (impl_->reconnect_thread.joinable() || impl_->state != Impl::State::kStreaming) {
    return Status(Errc::kInvalid, strf("softwareTrigger() on camera '%s' while not streaming", impl_->label()));
  }
  GError* error = nullptr;
  arv_camera_software_trigger(impl_->camera, &error);
  if (error != nullptr) {
    return Status(Errc::kIo, strf("TriggerSoftware on camera '%s' failed: %s", impl_->label(), takeError(&error).c_str()));
  }
  return Status::ok();
}

const AravisStats& AravisCamera::stats() {
  impl_->stats.reconnect_attempts = impl_->reconnect_attempts.load();
  if (!impl_->reconnect_thread.joinable() && impl_->stream != nullptr) {
    guint64 completed = 0, failures = 0, underruns = 0;
    arv_stream_get_statistics(impl_->stream, &completed, &failures, &underruns);
    impl_->stats.stream_failures = failures;
    impl_->stats.stream_underruns = underruns;
  }
  return impl_->stats;
}

}  // namespace flyvo::hal
