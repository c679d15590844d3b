// The V4L2 backend's mmap buffers: requested and mapped at configure(), filled views at dequeue().
#include <sys/mman.h>

#include <cerrno>

#include "flyvo/hal/messages.h"
#include "flyvo/hal/pixel_convert.h"
#include "flyvo/hal/v4l2/v4l2_camera.h"
#include "v4l2_formats.h"

namespace flyvo::hal {

Status V4l2Camera::allocateBuffers(StreamConfig& config, std::string* adjusted) {
  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(config.buffer_count);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_REQBUFS, &req) < 0) {
    const int err = errno;
    if (err == EINVAL) {
      return Status(Errc::kUnsupported, formatText("%s does not support mmap streaming (VIDIOC_REQBUFS: EINVAL)",
                                                   options_.device_path.c_str()));
    }
    return ioError("VIDIOC_REQBUFS", err);
  }
  const int granted = static_cast<int>(req.count);
  if (granted < 2 || granted > kMaxBuffers) {
    // Free what the driver allocated so a later configure() starts clean.
    v4l2_requestbuffers none{};
    none.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    none.memory = V4L2_MEMORY_MMAP;
    xioctl(VIDIOC_REQBUFS, &none);
    return Status(Errc::kInvalid, formatText("%s granted %d buffers for %d requested (flyvo needs 2..%d)",
                                             options_.device_path.c_str(), granted, config.buffer_count, kMaxBuffers));
  }
  if (granted != config.buffer_count) {
    appendNote(adjusted, formatText("buffer_count %d -> %d (driver)", config.buffer_count, granted));
    config.buffer_count = granted;
  }
  buffer_count_ = granted;

  const bool convert_to_8 = config.deliver_gray8 && config.format != PixelFormat::kGray8;
  timestamps_monotonic_ = true;
  std::uint32_t timestamp_flags = 0;
  for (int i = 0; i < granted; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = static_cast<std::uint32_t>(i);
    if (xioctl(VIDIOC_QUERYBUF, &b) < 0) return ioError("VIDIOC_QUERYBUF", errno);
    const std::size_t needed = static_cast<std::size_t>(bytes_per_line_) * static_cast<std::size_t>(config.height);
    if (b.length < needed) {
      return Status(Errc::kInvalid, formatText("%s buffer %d is %u bytes, a frame needs %zu",
                                               options_.device_path.c_str(), i, b.length, needed));
    }
    void* p = sys_->mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, static_cast<long>(b.m.offset));
    if (p == MAP_FAILED) return ioError("mmap of a V4L2 buffer", errno);
    Buffer& buf = buffers_[static_cast<std::size_t>(i)];
    buf.mapped = p;
    buf.length = b.length;
    buf.with_user = false;
    if (convert_to_8) {
      buf.gray8.resize(config.width, config.height);
    }
    timestamp_flags = b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK;
  }
  if (timestamp_flags != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
    timestamps_monotonic_ = false;
    appendNote(adjusted,
               formatText("%s buffer timestamps are not CLOCK_MONOTONIC (flags 0x%x); frames are stamped at dequeue",
                          options_.device_path.c_str(), timestamp_flags));
  }
  return Status::ok();
}

void V4l2Camera::releaseBuffers() {
  bool had = false;
  for (int i = 0; i < buffer_count_; ++i) {
    Buffer& buf = buffers_[static_cast<std::size_t>(i)];
    if (buf.mapped != nullptr) sys_->munmap(buf.mapped, buf.length);
    buf.mapped = nullptr;
    buf.length = 0;
    buf.with_user = false;
    had = true;
  }
  buffer_count_ = 0;
  with_user_count_ = 0;
  if (had && fd_ >= 0) {
    v4l2_requestbuffers none{};
    none.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    none.memory = V4L2_MEMORY_MMAP;
    xioctl(VIDIOC_REQBUFS, &none);  // may fail after ENODEV; the fd is closed next anyway
  }
}

void V4l2Camera::fillFrame(int index, std::size_t /*bytes_used*/, FrameView* frame) {
  Buffer& buf = buffers_[static_cast<std::size_t>(index)];
  const auto* base = static_cast<const std::uint8_t*>(buf.mapped);
  const int w = config_.width;
  const int h = config_.height;
  frame->gray8 = {};
  frame->gray16 = {};
  switch (fourcc_) {
    case V4L2_PIX_FMT_GREY: frame->gray8 = {base, w, h, bytes_per_line_}; return;
    case V4L2_PIX_FMT_YUYV:
      yuyvToGray8(base, bytes_per_line_, w, h, buf.gray8.data(), w);
      frame->gray8 = buf.gray8.view().asConst();
      return;
    case V4L2_PIX_FMT_UYVY:
      uyvyToGray8(base, bytes_per_line_, w, h, buf.gray8.data(), w);
      frame->gray8 = buf.gray8.view().asConst();
      return;
    default: {
      const auto* base16 = reinterpret_cast<const std::uint16_t*>(base);
      const std::ptrdiff_t stride16 = bytes_per_line_ / 2;
      frame->gray16 = {base16, w, h, stride16};
      if (config_.deliver_gray8) {
        gray16ToGray8(base16, stride16, w, h, bits_, buf.gray8.data(), w);
        frame->gray8 = buf.gray8.view().asConst();
      }
      return;
    }
  }
}

}  // namespace flyvo::hal
