#pragma once
// V4L2 capture backend: mmap streaming from a /dev/video* node (GREY, Y10/Y12/Y16, YUYV/UYVY).
//
// Every system call goes through V4l2Syscalls, so tests run the backend against a fake device
// that implements the ioctl semantics; the default calls libc. All buffers are requested and
// mapped in configure(); after start() the backend allocates nothing. Buffers are recycled by
// index through a fixed array. On ENODEV the stream reports kDisconnected, and later dequeue()
// calls reopen the device on an exponential back-off once every borrowed frame is requeued.
// Destroying the camera unmaps its buffers: every FrameView it handed out dies with it.
// Not thread-safe: one thread drives a camera (configure, start, dequeue, requeue, stop).

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/hal/backoff.h"
#include "flyvo/hal/camera.h"
#include "flyvo/hal/sequence_tracker.h"
#include "flyvo/hal/stream_stats.h"

struct pollfd;
struct v4l2_buffer;

namespace flyvo::hal {

// The system-call seam. Same contract as libc: -1 (MAP_FAILED for mmap) and errno on failure.
class V4l2Syscalls {
 public:
  virtual ~V4l2Syscalls() = default;
  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, long offset) = 0;
  virtual int munmap(void* addr, std::size_t length) = 0;
  virtual int poll(pollfd* fds, unsigned long nfds, int timeout_ms) = 0;
};

// The libc implementation (a process-wide stateless object).
V4l2Syscalls& libcV4l2Syscalls();

struct V4l2Options {
  std::string device_path = "/dev/video0";
  // Borrowed for the camera's lifetime; nullptr selects libcV4l2Syscalls().
  V4l2Syscalls* syscalls = nullptr;
  // V4L2 gain is in device units. When > 0, StreamConfig::gain_db is divided by this to get
  // the control value; when 0, a requested gain is reported as not applied.
  double gain_db_per_unit = 0.0;
  bool auto_reconnect = true;
  std::int64_t reconnect_initial_ns = 100'000'000;  // first retry after 100 ms
  std::int64_t reconnect_max_ns = 2'000'000'000;    // doubling, capped at 2 s
};

// One format the device lists in VIDIOC_ENUM_FMT.
struct V4l2FormatInfo {
  std::uint32_t fourcc = 0;
  std::string fourcc_text;  // "GREY", "YUYV", ...
  std::string description;
  bool supported = false;  // flyvo can convert it
};

struct V4l2Stats : LiveStreamStats {
  std::uint64_t error_buffers = 0;             // V4L2_BUF_FLAG_ERROR, requeued and skipped
  std::uint64_t eagain = 0;                    // DQBUF said EAGAIN after poll said readable
  std::uint64_t non_monotonic_timestamps = 0;  // replaced by the dequeue time
};

class V4l2Camera final : public Camera {
 public:
  static constexpr int kMaxBuffers = 16;
  static constexpr int kMinBuffers = 4;

  explicit V4l2Camera(V4l2Options options);
  ~V4l2Camera() override;

  const char* backendName() const override { return "v4l2"; }

  // Opens the node and checks it is a streaming capture device. configure() calls it when
  // needed; call it first to list formats.
  Status open();
  bool isOpen() const { return fd_ >= 0; }
  const std::string& driverName() const { return driver_; }
  const std::string& cardName() const { return card_; }
  Result<std::vector<V4l2FormatInfo>> listFormats();

  ConfigResult configure(StreamConfig& config) override;
  Status start() override;
  void stop() override;
  DequeueResult dequeue(std::int64_t timeout_ns, FrameView* frame) override;
  void requeue(const FrameView& frame) override;
  Status lastError() const override { return last_error_; }

  const V4l2Stats& stats() const { return stats_; }
  // Effective stream after configure(): the fourcc in use and the frame interval granted.
  std::uint32_t fourcc() const { return fourcc_; }
  double grantedFps() const { return granted_fps_; }

 private:
  enum class State { kClosed, kOpen, kConfigured, kStreaming, kDisconnected };
  struct Buffer {
    void* mapped = nullptr;
    std::size_t length = 0;
    bool with_user = false;  // dequeued and not yet requeued
    Image8 gray8;            // conversion target, sized at configure
  };

  ConfigResult configureOpen(StreamConfig& config);
  Status negotiateFormat(StreamConfig& config, std::string* adjusted);
  void applyFrameInterval(StreamConfig& config, std::string* adjusted);
  void applyControls(StreamConfig& config, std::string* adjusted);
  Status allocateBuffers(StreamConfig& config, std::string* adjusted);
  void releaseBuffers();
  void closeDevice();
  DequeueResult markDisconnected(const char* call, int err);
  bool tryReconnect(std::int64_t now_ns);
  // Stamps and fills the frame of a buffer DQBUF returned, which is the user's from then on.
  void deliver(const v4l2_buffer& b, FrameView* frame);
  void fillFrame(int index, std::size_t bytes_used, FrameView* frame);
  int xioctl(unsigned long request, void* arg);
  Status ioError(const char* call, int err) const;

  V4l2Options options_;
  V4l2Syscalls* sys_;
  int fd_ = -1;
  State state_ = State::kClosed;
  std::string driver_;
  std::string card_;
  Status last_error_;

  StreamConfig config_;  // what the device granted, kept for reconnects
  bool have_config_ = false;
  std::uint32_t fourcc_ = 0;
  int bits_ = 8;  // significant bits of a 16-bit format
  int bytes_per_line_ = 0;
  double granted_fps_ = 0.0;
  bool timestamps_monotonic_ = true;
  float exposure_us_ = -1.0f;
  float gain_db_ = -1.0f;

  std::array<Buffer, kMaxBuffers> buffers_{};
  int buffer_count_ = 0;
  int with_user_count_ = 0;

  V4l2Stats stats_;
  SequenceTracker sequence_{32, false};
  Backoff backoff_;
};

}  // namespace flyvo::hal
