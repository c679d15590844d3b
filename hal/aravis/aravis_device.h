#pragma once
// The control side of an Aravis camera: opening it, the GenICam features a stream needs (pixel
// format, ROI, trigger, frame rate, exposure, gain), acquisition start/stop, the liveness probe
// and the control-lost signal. No buffers live here (aravis_stream.h holds them).

#include <arv.h>

#include <atomic>
#include <string>
#include <vector>

#include "flyvo/core/status.h"
#include "flyvo/hal/aravis/aravis_camera.h"
#include "flyvo/hal/camera.h"

namespace flyvo::hal {

// Takes the message out of a GError and frees it.
std::string takeError(GError** error);

class AravisDevice {
 public:
  // Borrows `options` for its lifetime.
  explicit AravisDevice(const AravisOptions& options);
  ~AravisDevice();
  AravisDevice(const AravisDevice&) = delete;
  AravisDevice& operator=(const AravisDevice&) = delete;

  Status open();
  // Drops the camera; the last reference releases the control privilege.
  void close();
  bool isOpen() const { return camera_ != nullptr; }
  ArvCamera* camera() const { return camera_; }
  bool isGigE() const { return is_gv_; }
  const std::string& deviceId() const { return device_id_; }
  // The camera as the user named it, with its DeviceID once known: for messages.
  const char* label() const { return label_.c_str(); }

  // Set from Aravis's heartbeat thread when the camera stops answering.
  bool controlLost() const { return control_lost_.load(std::memory_order_acquire); }
  void clearControlLost() { control_lost_.store(false); }

  std::vector<std::string> pixelFormats() const;
  // Sets pixel format, ROI, trigger, frame rate, exposure and gain as close to `config` as the
  // camera allows; `config` becomes what was granted and each change is noted in *adjusted.
  Status applyConfig(StreamConfig& config, std::string* adjusted);

  Status startAcquisition();
  void stopAcquisition();
  Status softwareTrigger();
  // A register read that goes to the camera (bootstrap register 0, no GenICam cache).
  bool probe(std::string* why) const;

  // The granted stream, after applyConfig().
  ArvPixelFormat pixelFormat() const { return pixel_format_; }
  int bits() const { return bits_; }
  int bytesPerPixel() const { return bytes_per_pixel_; }
  float exposureUs() const { return exposure_us_; }
  float gainDb() const { return gain_db_; }

 private:
  static void onControlLost(ArvDevice* device, gpointer self);
  void updateLabel();
  // Runs a GenICam command; a failure names it and the camera.
  Status command(const char* name, void (*run)(ArvCamera*, GError**));
  Status setPixelFormat(StreamConfig& config, std::string* adjusted);
  Status setRegion(StreamConfig& config, std::string* adjusted);
  Status setTrigger();
  void setFrameRate(StreamConfig& config, std::string* adjusted);
  void setExposure(StreamConfig& config, std::string* adjusted);
  void setGain(StreamConfig& config, std::string* adjusted);

  const AravisOptions& options_;
  ArvCamera* camera_ = nullptr;  // owned reference
  ArvDevice* device_ = nullptr;  // borrowed from camera_
  gulong control_lost_handler_ = 0;
  bool is_gv_ = false;
  std::string device_id_;
  std::string label_;
  std::atomic<bool> control_lost_{false};

  ArvPixelFormat pixel_format_ = 0;
  int bits_ = 8;
  int bytes_per_pixel_ = 1;
  float exposure_us_ = -1.0f;
  float gain_db_ = -1.0f;
};

}  // namespace flyvo::hal
