#include "aravis_device.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <string>
#include <vector>

#include "flyvo/hal/messages.h"

namespace flyvo::hal {

std::string takeError(GError** error) {
  if (error == nullptr || *error == nullptr) return "unknown error";
  std::string message = (*error)->message != nullptr ? (*error)->message : "unknown error";
  g_clear_error(error);
  return message;
}

namespace {

struct MonoFormat {
  const char* name;
  int bits;
  int bytes_per_pixel;
};
constexpr MonoFormat kMonoFormats[] = {{"Mono8", 8, 1}, {"Mono16", 16, 2}, {"Mono12", 12, 2}, {"Mono10", 10, 2}};

// GenICam TriggerSource names, by TriggerMode.
constexpr const char* kTriggerSources[] = {"free-run", "Software", "Line0"};
const char* triggerName(TriggerMode mode) { return kTriggerSources[static_cast<int>(mode)]; }

// A float feature with an auto mode (exposure, gain), by its Aravis accessors.
struct ManualFeature {
  const char* what;
  gboolean (*auto_available)(ArvCamera*, GError**);
  void (*set_auto)(ArvCamera*, ArvAuto, GError**);
  void (*bounds)(ArvCamera*, double*, double*, GError**);
  void (*set)(ArvCamera*, double, GError**);
  double (*get)(ArvCamera*, GError**);
};
constexpr ManualFeature kExposure{"exposure",
                                  arv_camera_is_exposure_auto_available,
                                  arv_camera_set_exposure_time_auto,
                                  arv_camera_get_exposure_time_bounds,
                                  arv_camera_set_exposure_time,
                                  arv_camera_get_exposure_time};
constexpr ManualFeature kGain{"gain",
                              arv_camera_is_gain_auto_available,
                              arv_camera_set_gain_auto,
                              arv_camera_get_gain_bounds,
                              arv_camera_set_gain,
                              arv_camera_get_gain};

// Switches the feature's auto mode off, writes `wanted` clamped to its bounds and returns what
// the camera granted.
double setManually(ArvCamera* camera, const ManualFeature& f, double wanted, std::string* adjusted) {
  GError* error = nullptr;
  if (f.auto_available(camera, &error)) f.set_auto(camera, ARV_AUTO_OFF, &error);
  g_clear_error(&error);
  double lo = 0.0, hi = 0.0;
  f.bounds(camera, &lo, &hi, &error);
  g_clear_error(&error);
  f.set(camera, hi > lo ? std::clamp(wanted, lo, hi) : wanted, &error);
  if (error != nullptr) appendNote(adjusted, std::string("setting ") + f.what + " failed: " + takeError(&error));
  const double granted = f.get(camera, &error);
  g_clear_error(&error);
  return granted;
}

}  // namespace

AravisDevice::AravisDevice(const AravisOptions& options) : options_(options) { updateLabel(); }

AravisDevice::~AravisDevice() { close(); }

void AravisDevice::updateLabel() {
  const std::string wanted = options_.in_process_fake  ? "in-process fake"
                             : options_.device.empty() ? "first found"
                                                       : options_.device;
  label_ = device_id_.empty() || device_id_ == wanted ? wanted : wanted + " (DeviceID " + device_id_ + ")";
}

void AravisDevice::onControlLost(ArvDevice* /*device*/, gpointer self) {
  static_cast<AravisDevice*>(self)->control_lost_.store(true, std::memory_order_release);
}

Status AravisDevice::open() {
  if (camera_ != nullptr) return Status::ok();
  GError* error = nullptr;
  if (options_.in_process_fake) {
    ArvDevice* fake = arv_fake_device_new("FLYVO-FAKE-0", &error);
    if (fake == nullptr) return Status(Errc::kIo, "cannot create the Aravis fake device: " + takeError(&error));
    camera_ = arv_camera_new_with_device(fake, &error);
    g_object_unref(fake);  // the camera keeps its own reference
  } else {
    camera_ = arv_camera_new(options_.device.empty() ? nullptr : options_.device.c_str(), &error);
  }
  if (camera_ == nullptr) {
    return Status(Errc::kNotFound, formatText("no Aravis camera matching '%s': %s",
                                              options_.device.empty() ? "(first found)" : options_.device.c_str(),
                                              takeError(&error).c_str()));
  }
  device_ = arv_camera_get_device(camera_);
  is_gv_ = arv_camera_is_gv_device(camera_);
  if (const char* id = arv_camera_get_device_id(camera_, &error); id != nullptr) {
    device_id_ = id;
  } else {
    g_clear_error(&error);
    device_id_.clear();
  }
  updateLabel();
  if (is_gv_) {
    // As root, Aravis would pick an AF_PACKET socket, which sees nothing on loopback or in
    // a namespace; the plain UDP socket works everywhere.
    arv_camera_gv_set_stream_options(
        camera_, options_.use_packet_socket ? ARV_GV_STREAM_OPTION_NONE : ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
    if (options_.packet_size > 0) {
      arv_camera_gv_set_packet_size(camera_, options_.packet_size, &error);
      if (error != nullptr) {
        const std::string why = takeError(&error);
        close();
        return Status(Errc::kInvalid,
                      formatText("camera '%s' refused packet size %d: %s", label(), options_.packet_size, why.c_str()));
      }
    }
  }
  control_lost_.store(false);
  control_lost_handler_ = g_signal_connect(device_, "control-lost", G_CALLBACK(&AravisDevice::onControlLost), this);
  return Status::ok();
}

void AravisDevice::close() {
  if (camera_ != nullptr) {
    if (control_lost_handler_ != 0) g_signal_handler_disconnect(device_, control_lost_handler_);
    control_lost_handler_ = 0;
    // Dropping the last reference releases the control privilege; a leaked reference would
    // lock every later client out of the camera.
    g_object_unref(camera_);
  }
  camera_ = nullptr;
  device_ = nullptr;
}

std::vector<std::string> AravisDevice::pixelFormats() const {
  std::vector<std::string> names;
  if (camera_ == nullptr) return names;
  guint n = 0;
  GError* error = nullptr;
  const char** list = arv_camera_dup_available_pixel_formats_as_strings(camera_, &n, &error);
  g_clear_error(&error);
  for (guint i = 0; list != nullptr && i < n; ++i) names.emplace_back(list[i]);
  g_free(list);
  return names;
}

Status AravisDevice::applyConfig(StreamConfig& config, std::string* adjusted) {
  if (Status s = setPixelFormat(config, adjusted); !s) return s;
  if (Status s = setRegion(config, adjusted); !s) return s;
  if (Status s = setTrigger(); !s) return s;
  setFrameRate(config, adjusted);
  setExposure(config, adjusted);
  setGain(config, adjusted);
  return Status::ok();
}

Status AravisDevice::setPixelFormat(StreamConfig& cfg, std::string* adjusted) {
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
    const auto any = std::find_if(std::begin(kMonoFormats), std::end(kMonoFormats),
                                  [&](const MonoFormat& f) { return has(f.name); });
    if (any == std::end(kMonoFormats)) {
      return Status(Errc::kUnsupported,
                    formatText("camera '%s' offers no mono pixel format (offered: %s; handled: Mono8, "
                               "Mono10, Mono12, Mono16)",
                               label(), offered_text.empty() ? "none" : offered_text.c_str()));
    }
    chosen = &*any;
    appendNote(adjusted, formatText("format %s not offered by camera '%s' (offered: %s); using %s",
                                    pixelFormatName(cfg.format), label(), offered_text.c_str(), chosen->name));
  }
  GError* error = nullptr;
  arv_camera_set_pixel_format_from_string(camera_, chosen->name, &error);
  if (error != nullptr) {
    return Status(Errc::kIo, formatText("camera '%s' refused PixelFormat %s: %s", label(), chosen->name,
                                        takeError(&error).c_str()));
  }
  pixel_format_ = arv_camera_get_pixel_format(camera_, &error);
  g_clear_error(&error);
  bits_ = chosen->bits;
  bytes_per_pixel_ = chosen->bytes_per_pixel;
  cfg.format = bits_ == 8 ? PixelFormat::kGray8 : PixelFormat::kGray16;
  return Status::ok();
}

Status AravisDevice::setRegion(StreamConfig& cfg, std::string* adjusted) {
  GError* error = nullptr;
  gint sensor_w = 0, sensor_h = 0;
  arv_camera_get_sensor_size(camera_, &sensor_w, &sensor_h, &error);
  g_clear_error(&error);
  gint wmin = 1, wmax = sensor_w, hmin = 1, hmax = sensor_h;
  arv_camera_get_width_bounds(camera_, &wmin, &wmax, &error);
  g_clear_error(&error);
  arv_camera_get_height_bounds(camera_, &hmin, &hmax, &error);
  g_clear_error(&error);
  const gint winc = std::max(1, arv_camera_get_width_increment(camera_, &error));
  g_clear_error(&error);
  const gint hinc = std::max(1, arv_camera_get_height_increment(camera_, &error));
  g_clear_error(&error);
  if (sensor_w <= 0) sensor_w = wmax;
  if (sensor_h <= 0) sensor_h = hmax;

  const int x = std::clamp(options_.offset_x, 0, std::max(0, sensor_w - wmin));
  const int y = std::clamp(options_.offset_y, 0, std::max(0, sensor_h - hmin));
  int w = std::clamp(cfg.width, wmin, std::max(wmin, std::min(wmax, sensor_w - x)));
  int h = std::clamp(cfg.height, hmin, std::max(hmin, std::min(hmax, sensor_h - y)));
  w -= (w - wmin) % winc;
  h -= (h - hmin) % hinc;
  arv_camera_set_region(camera_, x, y, w, h, &error);
  if (error != nullptr) {
    return Status(Errc::kInvalid, formatText("camera '%s' refused ROI %dx%d+%d+%d: %s", label(), w, h, x, y,
                                             takeError(&error).c_str()));
  }
  gint gx = 0, gy = 0, gw = 0, gh = 0;
  arv_camera_get_region(camera_, &gx, &gy, &gw, &gh, &error);
  if (error != nullptr)
    return Status(Errc::kIo, formatText("cannot read ROI of camera '%s': %s", label(), takeError(&error).c_str()));
  if (gw != cfg.width || gh != cfg.height || gx != options_.offset_x || gy != options_.offset_y) {
    appendNote(adjusted, formatText("ROI %dx%d+%d+%d -> %dx%d+%d+%d (sensor %dx%d)", cfg.width, cfg.height,
                                    options_.offset_x, options_.offset_y, gw, gh, gx, gy, sensor_w, sensor_h));
  }
  cfg.width = gw;
  cfg.height = gh;
  return Status::ok();
}

Status AravisDevice::setTrigger() {
  GError* error = nullptr;
  if (options_.trigger == TriggerMode::kFreeRun) {
    arv_camera_clear_triggers(camera_, &error);
    g_clear_error(&error);  // a camera without trigger features is free running anyway
    return Status::ok();
  }
  arv_camera_set_trigger(camera_, triggerName(options_.trigger), &error);
  if (error != nullptr) {
    return Status(Errc::kUnsupported, formatText("camera '%s' cannot trigger from %s: %s", label(),
                                                 triggerName(options_.trigger), takeError(&error).c_str()));
  }
  return Status::ok();
}

void AravisDevice::setFrameRate(StreamConfig& cfg, std::string* adjusted) {
  GError* error = nullptr;
  if (options_.trigger != TriggerMode::kFreeRun || cfg.fps <= 0.0) return;
  const bool available = arv_camera_is_frame_rate_available(camera_, &error);
  g_clear_error(&error);
  if (!available) {
    appendNote(adjusted, formatText("camera '%s' has no frame-rate control; %.3g Hz not applied", label(), cfg.fps));
    cfg.fps = 0.0;
    return;
  }
  double lo = 0.0, hi = 0.0;
  arv_camera_get_frame_rate_bounds(camera_, &lo, &hi, &error);
  g_clear_error(&error);
  const double wanted = hi > lo ? std::clamp(cfg.fps, lo, hi) : cfg.fps;
  arv_camera_set_frame_rate(camera_, wanted, &error);
  if (error != nullptr) {
    appendNote(adjusted, formatText("setting %.3g Hz failed: %s", cfg.fps, takeError(&error).c_str()));
  }
  const double granted = arv_camera_get_frame_rate(camera_, &error);
  g_clear_error(&error);
  if (std::abs(granted - cfg.fps) > 1e-3 * cfg.fps) {
    appendNote(adjusted, formatText("frame rate %.3f Hz -> %.3f Hz", cfg.fps, granted));
  }
  cfg.fps = granted;
}

void AravisDevice::setExposure(StreamConfig& cfg, std::string* adjusted) {
  GError* error = nullptr;
  const bool available = arv_camera_is_exposure_time_available(camera_, &error);
  g_clear_error(&error);
  exposure_us_ = -1.0f;
  if (!available) {
    if (cfg.exposure_us > 0.0) {
      appendNote(adjusted, formatText("camera '%s' has no exposure control; exposure left as is", label()));
      cfg.exposure_us = 0.0;
    }
    return;
  }
  if (cfg.exposure_us > 0.0) {
    const double granted = setManually(camera_, kExposure, cfg.exposure_us, adjusted);
    if (std::abs(granted - cfg.exposure_us) > 0.01 * cfg.exposure_us) {
      appendNote(adjusted, formatText("exposure %.0f us -> %.0f us", cfg.exposure_us, granted));
    }
    cfg.exposure_us = granted;
  }
  exposure_us_ = static_cast<float>(arv_camera_get_exposure_time(camera_, &error));
  g_clear_error(&error);
}

void AravisDevice::setGain(StreamConfig& cfg, std::string* adjusted) {
  GError* error = nullptr;
  gain_db_ = -1.0f;
  const bool available = arv_camera_is_gain_available(camera_, &error);
  g_clear_error(&error);
  if (!available) {
    if (cfg.gain_db >= 0.0) {
      appendNote(adjusted, formatText("camera '%s' has no gain control; gain left as is", label()));
      cfg.gain_db = -1.0;
    }
    return;
  }
  // SFNC's Gain is in dB; older cameras (and Aravis's fake) only have GainRaw in device units.
  const bool in_db = arv_camera_is_feature_available(camera_, "Gain", &error);
  g_clear_error(&error);
  if (cfg.gain_db >= 0.0) {
    const double granted = setManually(camera_, kGain, cfg.gain_db, adjusted);
    if (!in_db) appendNote(adjusted, "camera has only GainRaw: gain_db was written in device units");
    if (std::abs(granted - cfg.gain_db) > 0.01) {
      appendNote(adjusted, formatText("gain %.2f -> %.2f", cfg.gain_db, granted));
    }
    cfg.gain_db = granted;
  }
  if (in_db) gain_db_ = static_cast<float>(arv_camera_get_gain(camera_, &error));
  g_clear_error(&error);
}

Status AravisDevice::command(const char* name, void (*run)(ArvCamera*, GError**)) {
  GError* error = nullptr;
  run(camera_, &error);
  if (error != nullptr) {
    return Status(Errc::kIo, formatText("%s on camera '%s' failed: %s", name, label(), takeError(&error).c_str()));
  }
  return Status::ok();
}

Status AravisDevice::startAcquisition() { return command("AcquisitionStart", arv_camera_start_acquisition); }

void AravisDevice::stopAcquisition() {
  GError* error = nullptr;
  arv_camera_stop_acquisition(camera_, &error);
  g_clear_error(&error);
}

Status AravisDevice::softwareTrigger() { return command("TriggerSoftware", arv_camera_software_trigger); }

bool AravisDevice::probe(std::string* why) const {
  guint32 value = 0;
  GError* error = nullptr;
  if (arv_device_read_register(device_, 0, &value, &error)) return true;
  *why = "no frames and no answer to a register read: " + takeError(&error);
  return false;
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

}  // namespace flyvo::hal
