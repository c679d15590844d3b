#include "flyvo/hal/v4l2/v4l2_camera.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include "flyvo/core/clock.h"
#include "flyvo/hal/pixel_convert.h"

namespace flyvo::hal {

namespace {

class LibcSyscalls final : public V4l2Syscalls {
 public:
  int open(const char* path, int flags) override { return ::open(path, flags); }
  int close(int fd) override { return ::close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override { return ::ioctl(fd, request, arg); }
  void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, long offset) override {
    return ::mmap(addr, length, prot, flags, fd, static_cast<off_t>(offset));
  }
  int munmap(void* addr, std::size_t length) override { return ::munmap(addr, length); }
  int poll(pollfd* fds, unsigned long nfds, int timeout_ms) override {
    return ::poll(fds, static_cast<nfds_t>(nfds), timeout_ms);
  }
};

std::string strf(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string strf(const char* fmt, ...) {
  char buf[512];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

const char* errnoName(int err) {
  const char* name = strerrorname_np(err);
  return name != nullptr ? name : "unknown errno";
}

std::string fourccText(std::uint32_t fourcc) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xFF);
    s[static_cast<std::size_t>(i)] = (c >= 32 && c < 127) ? c : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

struct FormatTraits {
  std::uint32_t fourcc;
  PixelFormat format;
  int bits;             // significant bits per sample
  int bytes_per_pixel;  // in the packed line
};

constexpr FormatTraits kFormats[] = {
    {V4L2_PIX_FMT_GREY, PixelFormat::kGray8, 8, 1},   {V4L2_PIX_FMT_Y16, PixelFormat::kGray16, 16, 2},
    {V4L2_PIX_FMT_Y12, PixelFormat::kGray16, 12, 2},  {V4L2_PIX_FMT_Y10, PixelFormat::kGray16, 10, 2},
    {V4L2_PIX_FMT_YUYV, PixelFormat::kYuyv, 8, 2},    {V4L2_PIX_FMT_UYVY, PixelFormat::kUyvy, 8, 2},
};

const FormatTraits* traitsOf(std::uint32_t fourcc) {
  for (const auto& t : kFormats) {
    if (t.fourcc == fourcc) return &t;
  }
  return nullptr;
}

void appendNote(std::string* notes, const std::string& note) {
  if (!notes->empty()) *notes += "; ";
  *notes += note;
}

std::int64_t timevalToNs(const timeval& tv) {
  return static_cast<std::int64_t>(tv.tv_sec) * 1'000'000'000 + static_cast<std::int64_t>(tv.tv_usec) * 1000;
}

}  // namespace

V4l2Syscalls& libcV4l2Syscalls() {
  static LibcSyscalls syscalls;
  return syscalls;
}

V4l2Camera::V4l2Camera(V4l2Options options)
    : options_(std::move(options)),
      sys_(options_.syscalls != nullptr ? options_.syscalls : &libcV4l2Syscalls()),
      backoff_(options_.reconnect_initial_ns, options_.reconnect_max_ns) {}

V4l2Camera::~V4l2Camera() {
  stop();
  releaseBuffers();
  closeDevice();
}

int V4l2Camera::xioctl(unsigned long request, void* arg) {
  int r;
  do {
    r = sys_->ioctl(fd_, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

Status V4l2Camera::ioError(const char* call, int err) const {
  return Status(Errc::kIo, strf("%s failed on %s: %s (%s)", call, options_.device_path.c_str(),
                                errnoName(err), std::strerror(err)));
}

Status V4l2Camera::open() {
  if (fd_ >= 0) return Status::ok();
  const int fd = sys_->open(options_.device_path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    const Errc code = (err == ENOENT || err == ENODEV || err == ENXIO) ? Errc::kNotFound : Errc::kIo;
    return Status(code, strf("cannot open V4L2 device %s: %s (%s)", options_.device_path.c_str(),
                             errnoName(err), std::strerror(err)));
  }
  fd_ = fd;
  v4l2_capability cap{};
  if (xioctl(VIDIOC_QUERYCAP, &cap) < 0) {
    const int err = errno;
    closeDevice();
    return Status(Errc::kIo, strf("VIDIOC_QUERYCAP failed on %s: %s (is it a V4L2 node?)",
                                  options_.device_path.c_str(), errnoName(err)));
  }
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    closeDevice();
    return Status(Errc::kUnsupported,
                  strf("%s is not a single-planar video capture device (device caps 0x%08x)",
                       options_.device_path.c_str(), caps));
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    closeDevice();
    return Status(Errc::kUnsupported, strf("%s does not support streaming I/O (device caps 0x%08x)",
                                           options_.device_path.c_str(), caps));
  }
  driver_.assign(reinterpret_cast<const char*>(cap.driver), strnlen(reinterpret_cast<const char*>(cap.driver), sizeof cap.driver));
  card_.assign(reinterpret_cast<const char*>(cap.card), strnlen(reinterpret_cast<const char*>(cap.card), sizeof cap.card));
  state_ = State::kOpen;
  return Status::ok();
}

void V4l2Camera::closeDevice() {
  if (fd_ >= 0) sys_->close(fd_);
  fd_ = -1;
  if (state_ != State::kDisconnected) state_ = State::kClosed;
}

Result<std::vector<V4l2FormatInfo>> V4l2Camera::listFormats() {
  if (Status s = open(); !s) return s;
  std::vector<V4l2FormatInfo> formats;
  for (std::uint32_t index = 0; index < 64; ++index) {
    v4l2_fmtdesc desc{};
    desc.index = index;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(VIDIOC_ENUM_FMT, &desc) < 0) {
      if (errno == EINVAL) break;  // end of the list
      return ioError("VIDIOC_ENUM_FMT", errno);
    }
    V4l2FormatInfo info;
    info.fourcc = desc.pixelformat;
    info.fourcc_text = fourccText(desc.pixelformat);
    info.description.assign(reinterpret_cast<const char*>(desc.description),
                            strnlen(reinterpret_cast<const char*>(desc.description), sizeof desc.description));
    info.supported = traitsOf(desc.pixelformat) != nullptr;
    formats.push_back(std::move(info));
  }
  return formats;
}

ConfigResult V4l2Camera::configure(StreamConfig& config) {
  if (state_ == State::kStreaming) {
    return {ConfigStatus::kInvalid, "configure() while streaming on " + options_.device_path + "; call stop() first"};
  }
  if (with_user_count_ > 0) {
    return {ConfigStatus::kInvalid, strf("%d frame(s) from %s are still borrowed; requeue them before configure()",
                                         with_user_count_, options_.device_path.c_str())};
  }
  if (config.width <= 0 || config.height <= 0) {
    return {ConfigStatus::kInvalid, strf("stream size must be positive, got %dx%d", config.width, config.height)};
  }
  return configureOpen(config);
}

ConfigResult V4l2Camera::configureOpen(StreamConfig& config) {
  std::string adjusted;
  if (config.buffer_count < kMinBuffers || config.buffer_count > kMaxBuffers) {
    const int wanted = config.buffer_count;
    config.buffer_count = std::clamp(config.buffer_count, kMinBuffers, kMaxBuffers);
    appendNote(&adjusted, strf("buffer_count %d -> %d (V4L2 backend uses %d..%d)", wanted, config.buffer_count,
                               kMinBuffers, kMaxBuffers));
  }
  if (Status s = open(); !s) return {ConfigStatus::kInvalid, s.toString()};
  releaseBuffers();
  state_ = State::kOpen;

  if (Status s = negotiateFormat(config, &adjusted); !s) return {ConfigStatus::kInvalid, s.toString()};
  applyFrameInterval(config, &adjusted);
  applyControls(config, &adjusted);
  if (Status s = allocateBuffers(config, &adjusted); !s) {
    releaseBuffers();
    return {ConfigStatus::kInvalid, s.toString()};
  }
  config_ = config;
  have_config_ = true;
  state_ = State::kConfigured;
  if (adjusted.empty()) return {ConfigStatus::kValid, ""};
  return {ConfigStatus::kAdjusted, adjusted};
}

Status V4l2Camera::negotiateFormat(StreamConfig& config, std::string* adjusted) {
  auto listed = listFormats();
  if (!listed) return listed.status();
  std::string offered;
  for (const auto& f : *listed) offered += (offered.empty() ? "" : ", ") + f.fourcc_text;

  auto offeredHas = [&](std::uint32_t fourcc) {
    return std::any_of(listed->begin(), listed->end(), [&](const V4l2FormatInfo& f) { return f.fourcc == fourcc; });
  };
  // First the fourccs that are the requested format, then any format flyvo can convert.
  const FormatTraits* chosen = nullptr;
  for (const auto& t : kFormats) {
    if (t.format == config.format && offeredHas(t.fourcc)) {
      chosen = &t;
      break;
    }
  }
  if (chosen == nullptr) {
    for (const auto& t : kFormats) {
      if (offeredHas(t.fourcc)) {
        chosen = &t;
        break;
      }
    }
    if (chosen == nullptr) {
      return Status(Errc::kUnsupported,
                    strf("%s offers no pixel format flyvo handles (offered: %s; handled: GREY, Y10, Y12, Y16, YUYV, UYVY)",
                         options_.device_path.c_str(), offered.empty() ? "none" : offered.c_str()));
    }
    appendNote(adjusted, strf("format %s not offered by %s (offered: %s); using %s", pixelFormatName(config.format),
                              options_.device_path.c_str(), offered.c_str(), fourccText(chosen->fourcc).c_str()));
  }

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = static_cast<std::uint32_t>(config.width);
  fmt.fmt.pix.height = static_cast<std::uint32_t>(config.height);
  fmt.fmt.pix.pixelformat = chosen->fourcc;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (xioctl(VIDIOC_S_FMT, &fmt) < 0) return ioError("VIDIOC_S_FMT", errno);

  // Drivers do not fail S_FMT for an unknown format: they substitute one. Accept it only if
  // flyvo can convert it.
  const FormatTraits* granted = traitsOf(fmt.fmt.pix.pixelformat);
  if (granted == nullptr) {
    return Status(Errc::kUnsupported, strf("%s replaced %s by %s in VIDIOC_S_FMT, which flyvo does not handle",
                                           options_.device_path.c_str(), fourccText(chosen->fourcc).c_str(),
                                           fourccText(fmt.fmt.pix.pixelformat).c_str()));
  }
  if (granted->fourcc != chosen->fourcc) {
    appendNote(adjusted, strf("driver replaced %s by %s", fourccText(chosen->fourcc).c_str(),
                              fourccText(granted->fourcc).c_str()));
  }
  const int w = static_cast<int>(fmt.fmt.pix.width);
  const int h = static_cast<int>(fmt.fmt.pix.height);
  if (w <= 0 || h <= 0) {
    return Status(Errc::kInvalid, strf("%s granted an empty size %dx%d", options_.device_path.c_str(), w, h));
  }
  if (w != config.width || h != config.height) {
    appendNote(adjusted, strf("size %dx%d -> %dx%d", config.width, config.height, w, h));
  }
  const int min_line = w * granted->bytes_per_pixel;
  const int bpl = fmt.fmt.pix.bytesperline == 0 ? min_line : static_cast<int>(fmt.fmt.pix.bytesperline);
  if (bpl < min_line || bpl % granted->bytes_per_pixel != 0) {
    return Status(Errc::kInvalid, strf("%s reported bytesperline %d for %s width %d (needs >= %d)",
                                       options_.device_path.c_str(), bpl, fourccText(granted->fourcc).c_str(), w, min_line));
  }
  const std::size_t needed = static_cast<std::size_t>(bpl) * static_cast<std::size_t>(h);
  if (fmt.fmt.pix.sizeimage != 0 && fmt.fmt.pix.sizeimage < needed) {
    return Status(Errc::kInvalid, strf("%s reported sizeimage %u < bytesperline*height = %zu",
                                       options_.device_path.c_str(), fmt.fmt.pix.sizeimage, needed));
  }
  config.width = w;
  config.height = h;
  config.format = granted->format;
  if (!config.deliver_gray8 && (granted->format == PixelFormat::kYuyv || granted->format == PixelFormat::kUyvy)) {
    config.deliver_gray8 = true;
    appendNote(adjusted, "YUV is delivered as its 8-bit luma (deliver_gray8 -> true)");
  }
  fourcc_ = granted->fourcc;
  bits_ = granted->bits;
  bytes_per_line_ = bpl;
  return Status::ok();
}

void V4l2Camera::applyFrameInterval(StreamConfig& config, std::string* adjusted) {
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  const bool have_parm = xioctl(VIDIOC_G_PARM, &parm) == 0;
  auto fpsOf = [](const v4l2_fract& f) {
    return f.numerator == 0 ? 0.0 : static_cast<double>(f.denominator) / static_cast<double>(f.numerator);
  };
  granted_fps_ = have_parm ? fpsOf(parm.parm.capture.timeperframe) : 0.0;
  if (config.fps <= 0.0) {
    config.fps = granted_fps_;
    return;
  }
  if (!have_parm || !(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
    appendNote(adjusted, strf("%s has no frame-interval control; %.3g Hz left to the driver (%.3g Hz)",
                              options_.device_path.c_str(), config.fps, granted_fps_));
    config.fps = granted_fps_;
    return;
  }
  parm = {};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  parm.parm.capture.timeperframe.numerator = 1000;
  parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(config.fps * 1000.0));
  if (xioctl(VIDIOC_S_PARM, &parm) < 0) {
    const int err = errno;
    appendNote(adjusted, strf("VIDIOC_S_PARM for %.3g Hz failed (%s); frame rate left at %.3g Hz", config.fps,
                              errnoName(err), granted_fps_));
    config.fps = granted_fps_;
    return;
  }
  granted_fps_ = fpsOf(parm.parm.capture.timeperframe);
  if (std::abs(granted_fps_ - config.fps) > 1e-3 * config.fps) {
    appendNote(adjusted, strf("frame rate %.3f Hz -> %.3f Hz", config.fps, granted_fps_));
  }
  config.fps = granted_fps_;
}

void V4l2Camera::applyControls(StreamConfig& config, std::string* adjusted) {
  auto query = [&](std::uint32_t id, v4l2_queryctrl* q) {
    *q = {};
    q->id = id;
    return xioctl(VIDIOC_QUERYCTRL, q) == 0 && !(q->flags & V4L2_CTRL_FLAG_DISABLED);
  };
  auto setClamped = [&](const v4l2_queryctrl& q, long wanted, long* granted) {
    long v = std::clamp<long>(wanted, q.minimum, q.maximum);
    if (q.step > 1) v = q.minimum + ((v - q.minimum) / q.step) * q.step;
    v4l2_control c{};
    c.id = q.id;
    c.value = static_cast<std::int32_t>(v);
    if (xioctl(VIDIOC_S_CTRL, &c) < 0) return errno;
    if (xioctl(VIDIOC_G_CTRL, &c) == 0) v = c.value;
    *granted = v;
    return 0;
  };

  exposure_us_ = -1.0f;
  v4l2_queryctrl q{};
  const bool have_exposure = query(V4L2_CID_EXPOSURE_ABSOLUTE, &q);
  if (config.exposure_us > 0.0) {
    if (!have_exposure) {
      appendNote(adjusted, strf("%s has no V4L2_CID_EXPOSURE_ABSOLUTE; exposure left as is", options_.device_path.c_str()));
      config.exposure_us = 0.0;
    } else {
      v4l2_queryctrl qa{};
      if (query(V4L2_CID_EXPOSURE_AUTO, &qa)) {
        v4l2_control c{};
        c.id = V4L2_CID_EXPOSURE_AUTO;
        c.value = V4L2_EXPOSURE_MANUAL;
        if (xioctl(VIDIOC_S_CTRL, &c) < 0) {
          appendNote(adjusted, strf("could not switch auto exposure off (%s)", errnoName(errno)));
        }
      }
      long granted = 0;
      // EXPOSURE_ABSOLUTE counts in 100 us units.
      const int err = setClamped(q, std::lround(config.exposure_us / 100.0), &granted);
      if (err != 0) {
        appendNote(adjusted, strf("VIDIOC_S_CTRL exposure failed (%s); exposure left as is", errnoName(err)));
        config.exposure_us = 0.0;
      } else {
        const double granted_us = static_cast<double>(granted) * 100.0;
        if (std::abs(granted_us - config.exposure_us) > 0.01 * config.exposure_us + 1.0) {
          appendNote(adjusted, strf("exposure %.0f us -> %.0f us", config.exposure_us, granted_us));
        }
        config.exposure_us = granted_us;
        exposure_us_ = static_cast<float>(granted_us);
      }
    }
  } else if (have_exposure) {
    v4l2_control c{};
    c.id = V4L2_CID_EXPOSURE_ABSOLUTE;
    if (xioctl(VIDIOC_G_CTRL, &c) == 0) exposure_us_ = static_cast<float>(c.value) * 100.0f;
  }

  gain_db_ = -1.0f;
  if (config.gain_db >= 0.0) {
    v4l2_queryctrl qg{};
    const bool have_gain = query(V4L2_CID_GAIN, &qg) || query(V4L2_CID_ANALOGUE_GAIN, &qg);
    if (!have_gain) {
      appendNote(adjusted, strf("%s has no gain control; gain left as is", options_.device_path.c_str()));
      config.gain_db = -1.0;
    } else if (options_.gain_db_per_unit <= 0.0) {
      appendNote(adjusted, "gain in dB needs V4l2Options::gain_db_per_unit for this sensor; gain left as is");
      config.gain_db = -1.0;
    } else {
      long granted = 0;
      const int err = setClamped(qg, std::lround(config.gain_db / options_.gain_db_per_unit), &granted);
      if (err != 0) {
        appendNote(adjusted, strf("VIDIOC_S_CTRL gain failed (%s); gain left as is", errnoName(err)));
        config.gain_db = -1.0;
      } else {
        const double granted_db = static_cast<double>(granted) * options_.gain_db_per_unit;
        if (std::abs(granted_db - config.gain_db) > 0.5 * options_.gain_db_per_unit) {
          appendNote(adjusted, strf("gain %.2f dB -> %.2f dB", config.gain_db, granted_db));
        }
        config.gain_db = granted_db;
        gain_db_ = static_cast<float>(granted_db);
      }
    }
  }
}

Status V4l2Camera::allocateBuffers(StreamConfig& config, std::string* adjusted) {
  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(config.buffer_count);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_REQBUFS, &req) < 0) {
    const int err = errno;
    if (err == EINVAL) {
      return Status(Errc::kUnsupported, strf("%s does not support mmap streaming (VIDIOC_REQBUFS: EINVAL)",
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
    return Status(Errc::kInvalid, strf("%s granted %d buffers for %d requested (flyvo needs 2..%d)",
                                       options_.device_path.c_str(), granted, config.buffer_count, kMaxBuffers));
  }
  if (granted != config.buffer_count) {
    appendNote(adjusted, strf("buffer_count %d -> %d (driver)", config.buffer_count, granted));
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
      return Status(Errc::kInvalid, strf("%s buffer %d is %u bytes, a frame needs %zu", options_.device_path.c_str(), i,
                                         b.length, needed));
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
    appendNote(adjusted, strf("%s buffer timestamps are not CLOCK_MONOTONIC (flags 0x%x); frames are stamped at dequeue",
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

Status V4l2Camera::start() {
  if (state_ == State::kStreaming) return Status::ok();
  if (state_ == State::kDisconnected) {
    if (tryReconnect(nowNs())) return Status::ok();
    return last_error_;
  }
  if (state_ != State::kConfigured) {
    return Status(Errc::kInvalid, "start() on " + options_.device_path + " before a successful configure()");
  }
  for (int i = 0; i < buffer_count_; ++i) {
    if (buffers_[static_cast<std::size_t>(i)].with_user) continue;  // queued when the caller requeues it
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = static_cast<std::uint32_t>(i);
    if (xioctl(VIDIOC_QBUF, &b) < 0) return last_error_ = ioError("VIDIOC_QBUF", errno);
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(VIDIOC_STREAMON, &type) < 0) return last_error_ = ioError("VIDIOC_STREAMON", errno);
  state_ = State::kStreaming;
  return Status::ok();
}

void V4l2Camera::stop() {
  if (state_ != State::kStreaming) return;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  xioctl(VIDIOC_STREAMOFF, &type);  // returns every queued buffer to us; nothing to undo on error
  state_ = State::kConfigured;
}

DequeueResult V4l2Camera::markDisconnected(const char* call, int err) {
  ++stats_.disconnects;
  last_error_ = Status(Errc::kDisconnected,
                       strf("V4L2 device %s went away mid-stream (%s from %s) after %llu frames%s",
                            options_.device_path.c_str(), errnoName(err), call,
                            static_cast<unsigned long long>(stats_.frames),
                            options_.auto_reconnect ? "; reopening on a back-off" : ""));
  state_ = State::kDisconnected;
  backoff_.reset();
  backoff_.failed(nowNs());
  return DequeueResult::kDisconnected;
}

bool V4l2Camera::tryReconnect(std::int64_t now_ns) {
  ++stats_.reconnect_attempts;
  releaseBuffers();
  closeDevice();
  StreamConfig config = config_;
  const ConfigResult r = have_config_ ? configureOpen(config) : ConfigResult{ConfigStatus::kInvalid, "never configured"};
  Status started = r.status == ConfigStatus::kInvalid ? Status(Errc::kDisconnected, r.message) : Status::ok();
  if (started) {
    sequence_.rebase();  // the driver restarts its counter with the new stream
    started = start();
  }
  if (!started) {
    releaseBuffers();
    closeDevice();
    state_ = State::kDisconnected;
    backoff_.failed(now_ns);
    last_error_ = Status(Errc::kDisconnected,
                         strf("V4L2 device %s is disconnected; reopen attempt %d failed: %s", options_.device_path.c_str(),
                              backoff_.attempts(), started.message().c_str()));
    return false;
  }
  ++stats_.reconnects;
  backoff_.reset();
  return true;
}

DequeueResult V4l2Camera::dequeue(std::int64_t timeout_ns, FrameView* frame) {
  if (frame == nullptr) {
    last_error_ = Status(Errc::kInvalid, "dequeue() needs a FrameView to fill");
    return DequeueResult::kError;
  }
  std::int64_t now = nowNs();
  const std::int64_t deadline = now + std::max<std::int64_t>(0, timeout_ns);
  if (state_ == State::kDisconnected) {
    if (!options_.auto_reconnect || with_user_count_ > 0) return DequeueResult::kDisconnected;
    if (!backoff_.due(now)) {
      sleepForNs(std::min(backoff_.nextAttemptNs(), deadline) - now);
      now = nowNs();
      if (!backoff_.due(now)) return DequeueResult::kDisconnected;
    }
    if (!tryReconnect(now)) return DequeueResult::kDisconnected;
    now = nowNs();
  }
  if (state_ != State::kStreaming) {
    last_error_ = Status(Errc::kInvalid, "dequeue() on " + options_.device_path + " while not streaming");
    return DequeueResult::kError;
  }
  // Past the deadline the loop still takes a frame that is already there (poll with 0 ms),
  // but gives up after a few rounds so a device that keeps saying "readable" yet answers
  // EAGAIN cannot spin forever.
  int late_rounds = 0;
  for (;;) {
    if (now >= deadline && ++late_rounds > 4) {
      ++stats_.timeouts;
      return DequeueResult::kTimeout;
    }
    const std::int64_t remaining_ns = std::max<std::int64_t>(0, deadline - now);
    pollfd p{};
    p.fd = fd_;
    p.events = POLLIN;
    const int timeout_ms = static_cast<int>((remaining_ns + 999'999) / 1'000'000);
    const int r = sys_->poll(&p, 1, timeout_ms);
    if (r < 0) {
      if (errno == EINTR) {
        now = nowNs();
        continue;
      }
      last_error_ = ioError("poll", errno);
      return DequeueResult::kError;
    }
    if (r == 0) {
      ++stats_.timeouts;
      return DequeueResult::kTimeout;
    }
    // Readable, or POLLERR/POLLHUP: DQBUF says which.
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (xioctl(VIDIOC_DQBUF, &b) < 0) {
      const int err = errno;
      if (err == EAGAIN) {
        ++stats_.eagain;
        now = nowNs();
        continue;
      }
      if (err == ENODEV || err == ENXIO) return markDisconnected("VIDIOC_DQBUF", err);
      last_error_ = ioError("VIDIOC_DQBUF", err);
      return DequeueResult::kError;
    }
    const int index = static_cast<int>(b.index);
    if (index < 0 || index >= buffer_count_ || buffers_[static_cast<std::size_t>(index)].with_user) {
      last_error_ = Status(Errc::kIo, strf("VIDIOC_DQBUF on %s returned buffer %d, which was not queued (%d buffers)",
                                           options_.device_path.c_str(), index, buffer_count_));
      return DequeueResult::kError;
    }
    const std::size_t needed = static_cast<std::size_t>(bytes_per_line_) * static_cast<std::size_t>(config_.height);
    const bool truncated = b.bytesused != 0 && b.bytesused < needed;
    if ((b.flags & V4L2_BUF_FLAG_ERROR) || truncated) {
      // A corrupt frame still consumed a sequence number, so the next good one shows the gap.
      ++stats_.error_buffers;
      if (xioctl(VIDIOC_QBUF, &b) < 0) {
        const int err = errno;
        if (err == ENODEV || err == ENXIO) return markDisconnected("VIDIOC_QBUF", err);
        last_error_ = ioError("VIDIOC_QBUF", err);
        return DequeueResult::kError;
      }
      now = nowNs();
      continue;
    }

    const SequenceTracker::Step step = sequence_.update(b.sequence);
    ++stats_.frames;
    stats_.dropped += step.dropped_before;
    FrameMeta& meta = frame->meta;
    meta = FrameMeta{};
    meta.t_received_ns = nowNs();
    if (timestamps_monotonic_ && (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
      meta.t_ns = timevalToNs(b.timestamp);
      if ((b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE && exposure_us_ > 0.0f) {
        meta.t_exposure_mid_ns = meta.t_ns + static_cast<std::int64_t>(exposure_us_ * 500.0f);
      }
    } else {
      ++stats_.non_monotonic_timestamps;
      meta.t_ns = meta.t_received_ns;
    }
    meta.sequence = step.sequence;
    meta.dropped_before = step.dropped_before;
    meta.exposure_us = exposure_us_;
    meta.gain_db = gain_db_;
    meta.buffer_index = index;
    fillFrame(index, b.bytesused, frame);
    buffers_[static_cast<std::size_t>(index)].with_user = true;
    ++with_user_count_;
    return DequeueResult::kFrame;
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
    case V4L2_PIX_FMT_GREY:
      frame->gray8 = {base, w, h, bytes_per_line_};
      return;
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

void V4l2Camera::requeue(const FrameView& frame) {
  const int index = frame.meta.buffer_index;
  if (index < 0 || index >= buffer_count_ || !buffers_[static_cast<std::size_t>(index)].with_user) {
    last_error_ = Status(Errc::kInvalid, strf("requeue() of buffer %d on %s, which is not dequeued", index,
                                              options_.device_path.c_str()));
    return;
  }
  buffers_[static_cast<std::size_t>(index)].with_user = false;
  --with_user_count_;
  if (state_ != State::kStreaming) return;  // queued again at the next start()
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = static_cast<std::uint32_t>(index);
  if (xioctl(VIDIOC_QBUF, &b) < 0) {
    const int err = errno;
    if (err == ENODEV || err == ENXIO) {
      markDisconnected("VIDIOC_QBUF", err);
      return;
    }
    last_error_ = ioError("VIDIOC_QBUF", err);
  }
}

}  // namespace flyvo::hal
