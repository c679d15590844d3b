#pragma once
// Aravis backend: GigE Vision / USB3 Vision cameras (and Aravis's in-process fake camera)
// behind the flyvo::hal::Camera interface.
//
// configure() opens the camera, sets pixel format, ROI, frame rate, exposure, gain and trigger,
// creates the stream and allocates a fixed pool of frame buffers; start() pushes the pool and
// starts acquisition; after that flyvo's side allocates nothing. Buffers are recycled by index.
// GigE stream options are set on purpose: the AF_PACKET socket is off by default (as root it
// can deliver nothing in a network namespace or on loopback) and the socket receive buffer
// is a fixed size.
//
// Time: FrameMeta::t_ns is the host time at which Aravis got the frame's first packet (its
// buffer "system timestamp", wall clock) moved onto CLOCK_MONOTONIC. The camera's own tick
// timestamp is not mapped onto the host clock yet. Frame ids are GigE block ids: 16 bit, skipping 0; they are unwrapped
// and gaps counted as drops.
//
// Disconnects: losing control (heartbeat) or a failed register probe after a stall gives
// kDisconnected with a message naming the camera; later dequeue() calls reopen it on an
// exponential back-off once every borrowed frame has been requeued. The reopen attempts run on
// a worker thread (reopening blocks for seconds), so dequeue() keeps to its timeout meanwhile.
// One thread drives a camera; destroying it frees its buffers and every view into them.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flyvo/core/status.h"
#include "flyvo/hal/camera.h"
#include "flyvo/hal/stream_stats.h"

namespace flyvo::hal {

enum class TriggerMode {
  kFreeRun,   // the camera runs at the configured frame rate
  kSoftware,  // one frame per AravisCamera::softwareTrigger()
  kLine0,     // external trigger on input line 0
};

struct AravisOptions {
  // Aravis device id ("Aravis-Fake-GV01"), serial number, or IPv4 address ("192.0.2.7").
  // Empty: the first camera Aravis finds.
  std::string device;
  // Use Aravis's in-process fake camera (arv_fake_device_new) instead of opening `device`:
  // no network at all, for unit tests.
  bool in_process_fake = false;
  int offset_x = 0;  // ROI origin on the sensor, pixels
  int offset_y = 0;
  TriggerMode trigger = TriggerMode::kFreeRun;
  // GigE only.
  // Fixed receive buffer. 4 MiB holds ~11 frames of 752x480 Mono8; 2 MiB lost packets on a
  // loaded 2-core machine. The kernel caps it at net.core.rmem_max.
  int socket_buffer_bytes = 4 * 1024 * 1024;
  bool use_packet_socket = false;  // AF_PACKET socket (root only, real NICs only)
  int packet_size = 0;             // 0: keep the camera's GevSCPSPacketSize
  // > 0: SCHED_FIFO priority (1..99) for Aravis's stream thread, set from inside it when it
  // starts; needs CAP_SYS_NICE. A starved stream thread loses frames to buffer underruns.
  int stream_thread_priority = 0;
  // No frame for this long makes dequeue() probe the camera with a register read.
  std::int64_t stall_probe_ns = 1'000'000'000;
  bool auto_reconnect = true;
  std::int64_t reconnect_initial_ns = 200'000'000;
  std::int64_t reconnect_max_ns = 3'000'000'000;
};

struct AravisDeviceInfo {
  std::string id;
  std::string vendor;
  std::string model;
  std::string serial;
  std::string address;   // IP for GigE, bus for USB
  std::string protocol;  // "GigEVision", "USB3Vision", "Fake"
};

struct AravisStats : LiveStreamStats {
  std::uint64_t incomplete = 0;       // buffers Aravis returned without SUCCESS, requeued
  std::uint64_t stream_failures = 0;  // Aravis's own counters, read at stop() / on demand
  std::uint64_t stream_underruns = 0;
};

class AravisCamera final : public Camera {
 public:
  static constexpr int kMaxBuffers = 32;
  static constexpr int kMinBuffers = 4;

  explicit AravisCamera(AravisOptions options);
  ~AravisCamera() override;

  // Every camera Aravis can see (GigE discovery broadcasts on every interface).
  static Result<std::vector<AravisDeviceInfo>> listDevices();

  const char* backendName() const override { return "aravis"; }

  // Opens the camera; configure() calls it when needed.
  Status open();
  bool isOpen() const;
  // Names of the camera's PixelFormat entries, once open.
  std::vector<std::string> pixelFormats() const;
  const std::string& deviceId() const;

  ConfigResult configure(StreamConfig& config) override;
  Status start() override;
  void stop() override;
  DequeueResult dequeue(std::int64_t timeout_ns, FrameView* frame) override;
  void requeue(const FrameView& frame) override;
  Status lastError() const override;

  // Fires one frame in TriggerMode::kSoftware.
  Status softwareTrigger();

  // Whether the stream thread runs SCHED_FIFO as AravisOptions::stream_thread_priority asked.
  bool streamThreadRealtime() const;

  // Refreshes Aravis's stream counters into the stats.
  const AravisStats& stats();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;  // owned; keeps GLib/Aravis types out of this header
};

}  // namespace flyvo::hal
