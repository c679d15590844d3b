#pragma once
// A fake V4L2 capture node behind the V4l2Syscalls seam. It implements the ioctl semantics the
// backend relies on (QUERYCAP, ENUM_FMT, S_FMT/G_FMT, S_PARM/G_PARM, REQBUFS, QUERYBUF,
// QBUF/DQBUF, STREAMON/OFF, QUERYCTRL/G_CTRL/S_CTRL) with memfd-backed mmap buffers, and
// injects faults: failing ioctls, EAGAIN bursts, ENODEV mid-stream, sequence gaps, error
// buffers. A frame is "captured" when DQBUF takes a queued buffer, so tests are deterministic
// and never wait. Nothing here allocates on the QBUF/DQBUF/poll path.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flyvo/hal/v4l2/v4l2_camera.h"

namespace flyvo::hal::testing {

struct FakeControl {
  std::uint32_t id = 0;
  std::int32_t minimum = 0;
  std::int32_t maximum = 0;
  std::int32_t step = 1;
  std::int32_t value = 0;
};

struct FakeV4l2Config {
  std::string path = "/dev/video-fake0";
  std::vector<std::uint32_t> formats;  // ENUM_FMT order; the first is the driver's default
  int max_width = 1280;
  int max_height = 1024;
  int line_padding = 0;            // bytes added to each line
  bool has_frame_interval = true;  // G_PARM/S_PARM supported
  std::vector<double> frame_rates = {30.0, 60.0, 70.0, 90.0};
  std::vector<FakeControl> controls;
  int max_buffers = 8;
  std::uint32_t timestamp_flags = 0x2000;  // V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC
  std::uint32_t first_sequence = 0;
  std::int64_t frame_period_ns = 14'285'714;  // spacing of the fake timestamps (70 Hz)
  bool fill_pixels = true;                    // false: leave buffer contents alone (benchmarks of the backend itself)
};

class FakeV4l2Device final : public V4l2Syscalls {
 public:
  static constexpr int kMaxBuffers = 32;

  explicit FakeV4l2Device(FakeV4l2Config config);
  ~FakeV4l2Device() override;

  int open(const char* path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, long offset) override;
  int munmap(void* addr, std::size_t length) override;
  int poll(pollfd* fds, unsigned long nfds, int timeout_ms) override;

  // Fault injection.
  void failNext(unsigned long request, int err, int times = 1);
  void eagainBurst(int count) { eagain_burst_ = count; }
  void unplugAtFrame(std::uint64_t frame_number) { unplug_at_ = frame_number; }
  void unplug() { unplugged_ = true; }
  void replug();
  void skipSequenceAt(std::uint64_t frame_number, std::uint32_t skipped);
  void errorBufferAt(std::uint64_t frame_number) { error_at_ = frame_number; }

  // Inspection.
  int openFds() const { return open_fds_; }
  int mappings() const { return mappings_; }
  int allocatedBuffers() const { return buffer_count_; }
  bool streaming() const { return streaming_; }
  std::uint64_t framesCaptured() const { return frames_; }
  std::int64_t lastTimestampNs() const { return last_timestamp_ns_; }
  std::uint32_t fourcc() const { return fourcc_; }
  int width() const { return width_; }
  int height() const { return height_; }
  int bytesPerLine() const { return bytes_per_line_; }
  double frameRate() const { return fps_; }
  std::int32_t controlValue(std::uint32_t id) const;
  int queued() const { return queue_size_; }

  // The full-depth sample at (x, y) of captured frame number n, for `bits` 8..16.
  static std::uint16_t sample(int x, int y, std::uint64_t n, int bits);

 private:
  struct Injection {
    unsigned long request = 0;
    int err = 0;
    int times = 0;
  };
  int ioctlImpl(unsigned long request, void* arg);
  void fillFrame(int index, std::uint64_t n);
  void freeBuffers();
  int bytesPerPixel(std::uint32_t fourcc) const;

  FakeV4l2Config config_;
  int open_fds_ = 0;
  int next_fd_ = 100;
  bool unplugged_ = false;

  std::uint32_t fourcc_ = 0;
  int width_ = 640;
  int height_ = 480;
  int bytes_per_line_ = 0;
  std::size_t size_image_ = 0;
  double fps_ = 30.0;

  int memfd_ = -1;
  std::size_t buffer_stride_ = 0;  // page-aligned distance between buffers in the memfd
  int buffer_count_ = 0;
  std::uint8_t* writer_ = nullptr;  // the fake's own mapping of the whole memfd
  std::array<bool, kMaxBuffers> queued_flag_{};
  std::array<int, kMaxBuffers> mapped_per_buffer_{};
  std::array<int, kMaxBuffers> queue_{};
  int queue_head_ = 0;
  int queue_size_ = 0;
  int mappings_ = 0;

  bool streaming_ = false;
  std::uint32_t sequence_ = 0;
  std::uint64_t frames_ = 0;
  std::int64_t stream_start_ns_ = 0;
  std::int64_t last_timestamp_ns_ = 0;

  std::array<Injection, 8> injections_{};
  int eagain_burst_ = 0;
  std::uint64_t unplug_at_ = UINT64_MAX;
  std::uint64_t skip_at_ = UINT64_MAX;
  std::uint32_t skip_count_ = 0;
  std::uint64_t error_at_ = UINT64_MAX;
};

}  // namespace flyvo::hal::testing
