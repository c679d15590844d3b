#include "fake_v4l2_device.h"

#include <linux/videodev2.h>
#include <poll.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "flyvo/core/clock.h"

namespace flyvo::hal::testing {

namespace {
int fail(int err) {
  errno = err;
  return -1;
}
}  // namespace

FakeV4l2Device::FakeV4l2Device(FakeV4l2Config config) : config_(std::move(config)) {
  if (config_.formats.empty()) config_.formats.push_back(V4L2_PIX_FMT_GREY);
  fourcc_ = config_.formats.front();
  width_ = std::min(640, config_.max_width);
  height_ = std::min(480, config_.max_height);
  bytes_per_line_ = width_ * bytesPerPixel(fourcc_) + config_.line_padding;
  size_image_ = static_cast<std::size_t>(bytes_per_line_) * static_cast<std::size_t>(height_);
  fps_ = config_.frame_rates.empty() ? 30.0 : config_.frame_rates.front();
}

FakeV4l2Device::~FakeV4l2Device() { freeBuffers(); }

int FakeV4l2Device::bytesPerPixel(std::uint32_t fourcc) const {
  switch (fourcc) {
    case V4L2_PIX_FMT_GREY: return 1;
    case V4L2_PIX_FMT_Y10:
    case V4L2_PIX_FMT_Y12:
    case V4L2_PIX_FMT_Y16:
    case V4L2_PIX_FMT_YUYV:
    case V4L2_PIX_FMT_UYVY: return 2;
    default: return 1;  // compressed formats: a generous one byte per pixel
  }
}

std::uint16_t FakeV4l2Device::sample(int x, int y, std::uint64_t n, int bits) {
  const std::uint32_t mask = (bits >= 16) ? 0xFFFFu : ((1u << bits) - 1u);
  // Steps of several codes per pixel so that every bit, low and high, varies across the image.
  const std::uint64_t v = static_cast<std::uint64_t>(x) * 37u + static_cast<std::uint64_t>(y) * 101u + n * 13u;
  return static_cast<std::uint16_t>((v * 0x9E37u >> 4) & mask);
}

void FakeV4l2Device::failNext(unsigned long request, int err, int times) {
  for (auto& inj : injections_) {
    if (inj.times == 0) {
      inj = {request, err, times};
      return;
    }
  }
}

void FakeV4l2Device::replug() {
  unplugged_ = false;
  unplug_at_ = UINT64_MAX;
}

void FakeV4l2Device::skipSequenceAt(std::uint64_t frame_number, std::uint32_t skipped) {
  skip_at_ = frame_number;
  skip_count_ = skipped;
}

std::int32_t FakeV4l2Device::controlValue(std::uint32_t id) const {
  for (const auto& c : config_.controls) {
    if (c.id == id) return c.value;
  }
  return INT32_MIN;
}

int FakeV4l2Device::open(const char* path, int /*flags*/) {
  if (unplugged_ || config_.path != path) return fail(ENOENT);
  ++open_fds_;
  return next_fd_++;
}

int FakeV4l2Device::close(int fd) {
  if (fd < 100 || fd >= next_fd_ || open_fds_ == 0) return fail(EBADF);
  --open_fds_;
  if (open_fds_ == 0) {
    // Closing the last file handle stops streaming and frees unmapped buffers, as vb2 does.
    streaming_ = false;
    queue_size_ = 0;
    queued_flag_.fill(false);
    if (mappings_ == 0) freeBuffers();
  }
  return 0;
}

void FakeV4l2Device::freeBuffers() {
  if (writer_ != nullptr) ::munmap(writer_, buffer_stride_ * static_cast<std::size_t>(buffer_count_));
  writer_ = nullptr;
  if (memfd_ >= 0) ::close(memfd_);
  memfd_ = -1;
  buffer_count_ = 0;
  queue_size_ = 0;
  queued_flag_.fill(false);
}

int FakeV4l2Device::ioctl(int fd, unsigned long request, void* arg) {
  if (fd < 100 || fd >= next_fd_) return fail(EBADF);
  for (auto& inj : injections_) {
    if (inj.times > 0 && inj.request == request) {
      --inj.times;
      return fail(inj.err);
    }
  }
  if (unplugged_) return fail(ENODEV);
  return ioctlImpl(request, arg);
}

int FakeV4l2Device::ioctlImpl(unsigned long request, void* arg) {
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      *cap = {};
      std::strncpy(reinterpret_cast<char*>(cap->driver), "flyvo-fake", sizeof cap->driver - 1);
      std::strncpy(reinterpret_cast<char*>(cap->card), "Fake global-shutter sensor", sizeof cap->card - 1);
      cap->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      cap->capabilities = cap->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* desc = static_cast<v4l2_fmtdesc*>(arg);
      if (desc->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || desc->index >= config_.formats.size()) return fail(EINVAL);
      const std::uint32_t index = desc->index;
      *desc = {};
      desc->index = index;
      desc->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      desc->pixelformat = config_.formats[index];
      std::strncpy(reinterpret_cast<char*>(desc->description), "fake format", sizeof desc->description - 1);
      return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT: {
      auto* fmt = static_cast<v4l2_format*>(arg);
      if (fmt->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (request == VIDIOC_S_FMT) {
        if (streaming_ || buffer_count_ > 0) return fail(EBUSY);
        const std::uint32_t wanted = fmt->fmt.pix.pixelformat;
        // Real drivers substitute their default for a format they lack instead of failing.
        fourcc_ = std::find(config_.formats.begin(), config_.formats.end(), wanted) != config_.formats.end()
                      ? wanted
                      : config_.formats.front();
        width_ = std::clamp(static_cast<int>(fmt->fmt.pix.width), 16, config_.max_width) & ~1;
        height_ = std::clamp(static_cast<int>(fmt->fmt.pix.height), 16, config_.max_height) & ~1;
        bytes_per_line_ = width_ * bytesPerPixel(fourcc_) + config_.line_padding;
        size_image_ = static_cast<std::size_t>(bytes_per_line_) * static_cast<std::size_t>(height_);
      }
      fmt->fmt.pix = {};
      fmt->fmt.pix.width = static_cast<std::uint32_t>(width_);
      fmt->fmt.pix.height = static_cast<std::uint32_t>(height_);
      fmt->fmt.pix.pixelformat = fourcc_;
      fmt->fmt.pix.field = V4L2_FIELD_NONE;
      fmt->fmt.pix.bytesperline = static_cast<std::uint32_t>(bytes_per_line_);
      fmt->fmt.pix.sizeimage = static_cast<std::uint32_t>(size_image_);
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      if (!config_.has_frame_interval) return fail(ENOTTY);
      auto* parm = static_cast<v4l2_streamparm*>(arg);
      if (parm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (request == VIDIOC_S_PARM) {
        const v4l2_fract tpf = parm->parm.capture.timeperframe;
        if (tpf.numerator != 0 && tpf.denominator != 0 && !config_.frame_rates.empty()) {
          const double wanted = static_cast<double>(tpf.denominator) / static_cast<double>(tpf.numerator);
          fps_ = *std::min_element(config_.frame_rates.begin(), config_.frame_rates.end(),
                                   [&](double a, double b) { return std::abs(a - wanted) < std::abs(b - wanted); });
        }
      }
      parm->parm.capture = {};
      parm->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      parm->parm.capture.timeperframe.numerator = 1000;
      parm->parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(fps_ * 1000.0));
      return 0;
    }
    case VIDIOC_QUERYCTRL: {
      auto* q = static_cast<v4l2_queryctrl*>(arg);
      for (const auto& c : config_.controls) {
        if (c.id == q->id) {
          *q = {};
          q->id = c.id;
          q->type = V4L2_CTRL_TYPE_INTEGER;
          q->minimum = c.minimum;
          q->maximum = c.maximum;
          q->step = c.step;
          q->default_value = c.value;
          std::strncpy(reinterpret_cast<char*>(q->name), "fake control", sizeof q->name - 1);
          return 0;
        }
      }
      return fail(EINVAL);
    }
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL: {
      auto* ctl = static_cast<v4l2_control*>(arg);
      for (auto& c : config_.controls) {
        if (c.id != ctl->id) continue;
        if (request == VIDIOC_S_CTRL) {
          // v4l2-ctrls clamps to the range and rounds to the step.
          std::int32_t v = std::clamp(ctl->value, c.minimum, c.maximum);
          if (c.step > 1) v = c.minimum + ((v - c.minimum + c.step / 2) / c.step) * c.step;
          c.value = std::min(v, c.maximum);
        }
        ctl->value = c.value;
        return 0;
      }
      return fail(EINVAL);
    }
    case VIDIOC_REQBUFS: {
      auto* req = static_cast<v4l2_requestbuffers*>(arg);
      if (req->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || req->memory != V4L2_MEMORY_MMAP) return fail(EINVAL);
      if (streaming_ || mappings_ > 0) return fail(EBUSY);
      freeBuffers();
      if (req->count == 0) return 0;
      const int count = std::min<int>(static_cast<int>(req->count), std::min(config_.max_buffers, kMaxBuffers));
      const std::size_t page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
      buffer_stride_ = (size_image_ + page - 1) / page * page;  // mmap offsets must be page aligned
      memfd_ = memfd_create("flyvo-fake-v4l2", MFD_CLOEXEC);
      if (memfd_ < 0) return -1;
      if (ftruncate(memfd_, static_cast<off_t>(buffer_stride_ * static_cast<std::size_t>(count))) != 0) {
        const int err = errno;
        freeBuffers();
        return fail(err);
      }
      void* p = ::mmap(nullptr, buffer_stride_ * static_cast<std::size_t>(count), PROT_READ | PROT_WRITE, MAP_SHARED,
                       memfd_, 0);
      if (p == MAP_FAILED) {
        const int err = errno;
        freeBuffers();
        return fail(err);
      }
      writer_ = static_cast<std::uint8_t*>(p);
      buffer_count_ = count;
      mapped_per_buffer_.fill(0);
      req->count = static_cast<std::uint32_t>(count);
      return 0;
    }
    case VIDIOC_QUERYBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->index >= static_cast<std::uint32_t>(buffer_count_)) {
        return fail(EINVAL);
      }
      const std::uint32_t index = b->index;
      *b = {};
      b->index = index;
      b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b->memory = V4L2_MEMORY_MMAP;
      b->length = static_cast<std::uint32_t>(size_image_);
      b->m.offset = static_cast<std::uint32_t>(buffer_stride_ * index);
      b->flags = config_.timestamp_flags | (queued_flag_[index] ? V4L2_BUF_FLAG_QUEUED : 0u) |
                 (mapped_per_buffer_[index] > 0 ? V4L2_BUF_FLAG_MAPPED : 0u);
      return 0;
    }
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP ||
          b->index >= static_cast<std::uint32_t>(buffer_count_) || queued_flag_[b->index]) {
        return fail(EINVAL);
      }
      queued_flag_[b->index] = true;
      queue_[static_cast<std::size_t>((queue_head_ + queue_size_) % kMaxBuffers)] = static_cast<int>(b->index);
      ++queue_size_;
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP) return fail(EINVAL);
      if (!streaming_) return fail(EINVAL);
      if (frames_ >= unplug_at_) {
        unplugged_ = true;
        return fail(ENODEV);
      }
      if (eagain_burst_ > 0) {
        --eagain_burst_;
        return fail(EAGAIN);
      }
      if (queue_size_ == 0) return fail(EAGAIN);
      const int index = queue_[static_cast<std::size_t>(queue_head_)];
      queue_head_ = (queue_head_ + 1) % kMaxBuffers;
      --queue_size_;
      queued_flag_[static_cast<std::size_t>(index)] = false;
      const std::uint64_t n = frames_++;
      if (n == skip_at_) sequence_ += skip_count_;
      const std::uint32_t seq = sequence_++;
      if (config_.fill_pixels) fillFrame(index, n);
      // Whole microseconds, since the timestamp travels as a timeval.
      last_timestamp_ns_ = (stream_start_ns_ + static_cast<std::int64_t>(n) * config_.frame_period_ns) / 1000 * 1000;
      *b = {};
      b->index = static_cast<std::uint32_t>(index);
      b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b->memory = V4L2_MEMORY_MMAP;
      b->bytesused = static_cast<std::uint32_t>(size_image_);
      b->length = static_cast<std::uint32_t>(size_image_);
      b->m.offset = static_cast<std::uint32_t>(buffer_stride_ * static_cast<std::size_t>(index));
      b->field = V4L2_FIELD_NONE;
      b->sequence = seq;
      b->flags = config_.timestamp_flags | V4L2_BUF_FLAG_MAPPED | V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
      if (n == error_at_) b->flags |= V4L2_BUF_FLAG_ERROR;
      b->timestamp.tv_sec = static_cast<time_t>(last_timestamp_ns_ / 1'000'000'000);
      b->timestamp.tv_usec = static_cast<suseconds_t>((last_timestamp_ns_ % 1'000'000'000) / 1000);
      return 0;
    }
    case VIDIOC_STREAMON: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE || buffer_count_ == 0) return fail(EINVAL);
      if (!streaming_) {
        streaming_ = true;
        sequence_ = config_.first_sequence;  // drivers restart the sequence at STREAMON
        frames_ = 0;
        // Whole microseconds, since the timestamp travels as a timeval.
        stream_start_ns_ = nowNs() / 1000 * 1000;
      }
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      streaming_ = false;
      queue_size_ = 0;
      queued_flag_.fill(false);
      return 0;
    }
    default: return fail(ENOTTY);
  }
}

void FakeV4l2Device::fillFrame(int index, std::uint64_t n) {
  std::uint8_t* base = writer_ + buffer_stride_ * static_cast<std::size_t>(index);
  for (int y = 0; y < height_; ++y) {
    std::uint8_t* row = base + static_cast<std::ptrdiff_t>(y) * bytes_per_line_;
    switch (fourcc_) {
      case V4L2_PIX_FMT_GREY:
        for (int x = 0; x < width_; ++x) row[x] = static_cast<std::uint8_t>(sample(x, y, n, 8));
        break;
      case V4L2_PIX_FMT_Y10:
      case V4L2_PIX_FMT_Y12:
      case V4L2_PIX_FMT_Y16: {
        const int bits = fourcc_ == V4L2_PIX_FMT_Y10 ? 10 : fourcc_ == V4L2_PIX_FMT_Y12 ? 12 : 16;
        for (int x = 0; x < width_; ++x) {
          const std::uint16_t v = sample(x, y, n, bits);
          std::memcpy(row + 2 * x, &v, 2);  // little endian, LSB aligned
        }
        break;
      }
      case V4L2_PIX_FMT_YUYV:
      case V4L2_PIX_FMT_UYVY: {
        const int luma = fourcc_ == V4L2_PIX_FMT_YUYV ? 0 : 1;
        for (int x = 0; x < width_; ++x) {
          const auto yv = static_cast<std::uint8_t>(sample(x, y, n, 8));
          row[2 * x + luma] = yv;
          row[2 * x + 1 - luma] = static_cast<std::uint8_t>(yv ^ 0x5A);  // chroma unlike luma
        }
        break;
      }
      default: std::memset(row, 0xAB, static_cast<std::size_t>(bytes_per_line_)); break;
    }
    // Line padding gets junk so a stride mistake shows.
    for (int p = width_ * bytesPerPixel(fourcc_); p < bytes_per_line_; ++p) row[p] = 0xEE;
  }
}

void* FakeV4l2Device::mmap(void* addr, std::size_t length, int prot, int flags, int fd, long offset) {
  if (fd < 100 || fd >= next_fd_) {
    errno = EBADF;
    return MAP_FAILED;
  }
  if (unplugged_) {
    errno = ENODEV;
    return MAP_FAILED;
  }
  if (buffer_stride_ == 0 || offset < 0 || static_cast<std::size_t>(offset) % buffer_stride_ != 0 ||
      static_cast<std::size_t>(offset) / buffer_stride_ >= static_cast<std::size_t>(buffer_count_) ||
      length > buffer_stride_) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  void* p = ::mmap(addr, length, prot, flags, memfd_, static_cast<off_t>(offset));
  if (p == MAP_FAILED) return p;
  ++mapped_per_buffer_[static_cast<std::size_t>(offset) / buffer_stride_];
  ++mappings_;
  return p;
}

int FakeV4l2Device::munmap(void* addr, std::size_t length) {
  if (::munmap(addr, length) != 0) return -1;
  if (mappings_ > 0) --mappings_;
  if (mappings_ == 0 && open_fds_ == 0) freeBuffers();
  return 0;
}

int FakeV4l2Device::poll(pollfd* fds, unsigned long nfds, int /*timeout_ms*/) {
  if (nfds != 1) return fail(EINVAL);
  fds->revents = 0;
  if (unplugged_ || frames_ >= unplug_at_ || !streaming_) {
    fds->revents = POLLERR;
    return 1;
  }
  if (queue_size_ > 0 || eagain_burst_ > 0) {
    fds->revents = POLLIN | POLLRDNORM;
    return 1;
  }
  return 0;  // nothing queued: the timeout elapses (without waiting; tests need no real time)
}

}  // namespace flyvo::hal::testing
