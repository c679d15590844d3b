#pragma once
// The camera hardware abstraction: one interface for every frame source (V4L2, Aravis,
// dataset replay, the synthetic renderer). Modelled on libcamera:
//   configure() once -> Valid / Adjusted / Invalid, and all buffers are allocated there;
//   start(); then dequeue() -> frame view, requeue() it when done; stop().
// After start() a backend allocates nothing. A FrameView borrows one of the backend's
// buffers from dequeue() until requeue(); the caller must requeue every frame it dequeues.

#include <cstdint>
#include <string>

#include "flyvo/core/image.h"
#include "flyvo/core/status.h"

namespace flyvo::hal {

enum class PixelFormat {
  kGray8,   // V4L2 GREY / GenICam Mono8
  kGray16,  // Y10/Y12/Y16, Mono12/Mono16, kept as 16 bit (LSB aligned)
  kYuyv,    // luma is extracted
  kUyvy,
};

const char* pixelFormatName(PixelFormat format);

struct StreamConfig {
  int width = 752;
  int height = 480;
  PixelFormat format = PixelFormat::kGray8;
  // Deliver 16-bit and YUV sources as 8-bit grey (what the tracker consumes).
  bool deliver_gray8 = true;
  double fps = 70.0;
  int buffer_count = 4;
  double exposure_us = 0.0;  // <= 0: leave the device's value
  double gain_db = -1.0;     // < 0: leave the device's value
};

enum class ConfigStatus { kValid, kAdjusted, kInvalid };

struct ConfigResult {
  ConfigStatus status = ConfigStatus::kInvalid;
  std::string message;  // what was adjusted, or why it is invalid
};

struct FrameMeta {
  std::int64_t t_ns = 0;                // sensor/driver timestamp on the monotonic clock
  std::int64_t t_exposure_mid_ns = -1;  // middle of exposure, -1 when unknown
  std::int64_t t_received_ns = 0;       // when the HAL handed it out (monotonic)
  std::uint64_t sequence = 0;           // device sequence, unwrapped
  std::uint32_t dropped_before = 0;     // frames missing since the previous one (sequence gap)
  float exposure_us = -1.0f;
  float gain_db = -1.0f;
  int buffer_index = -1;  // which fixed buffer this view points into
};

struct FrameView {
  ImageView8 gray8;    // set when the frame is (or was reduced to) 8-bit grey
  ImageView16 gray16;  // set when the stream delivers 16 bit
  FrameMeta meta;
};

enum class DequeueResult { kFrame, kTimeout, kEndOfStream, kDisconnected, kError };

class Camera {
 public:
  virtual ~Camera() = default;
  Camera() = default;
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;

  virtual const char* backendName() const = 0;

  // May adjust `config` to what the device can do; says what changed.
  virtual ConfigResult configure(StreamConfig& config) = 0;
  virtual Status start() = 0;
  virtual void stop() = 0;

  // Waits up to timeout_ns for a frame. On kFrame, *frame borrows a buffer until requeue().
  // On kDisconnected/kError, lastError() says what happened.
  virtual DequeueResult dequeue(std::int64_t timeout_ns, FrameView* frame) = 0;
  virtual void requeue(const FrameView& frame) = 0;

  virtual Status lastError() const = 0;

  // Frames the backend itself left out since start() because they could not be read (a
  // replay's missing or corrupt image): they show in the next frame's dropped_before as any
  // gap does, and are counted here apart from what a device drops. Read from the thread
  // that dequeues, or after it stopped.
  virtual std::uint64_t skippedFrames() const { return 0; }
};

}  // namespace flyvo::hal
