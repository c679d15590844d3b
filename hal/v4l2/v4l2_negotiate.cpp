// Format, frame-interval and control negotiation of the V4L2 backend (part of configure()).
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <iterator>

#include "flyvo/hal/messages.h"
#include "flyvo/hal/v4l2/v4l2_camera.h"
#include "v4l2_formats.h"

namespace flyvo::hal {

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
    info.supported = v4l2FormatTraits(desc.pixelformat) != nullptr;
    formats.push_back(std::move(info));
  }
  return formats;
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
  auto first = [&](auto&& fits) -> const V4l2FormatTraits* {
    const auto it = std::find_if(std::begin(kV4l2Formats), std::end(kV4l2Formats), fits);
    return it == std::end(kV4l2Formats) ? nullptr : &*it;
  };
  const V4l2FormatTraits* chosen =
      first([&](const V4l2FormatTraits& t) { return t.format == config.format && offeredHas(t.fourcc); });
  if (chosen == nullptr) {
    chosen = first([&](const V4l2FormatTraits& t) { return offeredHas(t.fourcc); });
    if (chosen == nullptr) {
      return Status(
          Errc::kUnsupported,
          formatText("%s offers no pixel format flyvo handles (offered: %s; handled: GREY, Y10, Y12, Y16, YUYV, UYVY)",
                     options_.device_path.c_str(), offered.empty() ? "none" : offered.c_str()));
    }
    appendNote(adjusted,
               formatText("format %s not offered by %s (offered: %s); using %s", pixelFormatName(config.format),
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
  const V4l2FormatTraits* granted = v4l2FormatTraits(fmt.fmt.pix.pixelformat);
  if (granted == nullptr) {
    return Status(Errc::kUnsupported, formatText("%s replaced %s by %s in VIDIOC_S_FMT, which flyvo does not handle",
                                                 options_.device_path.c_str(), fourccText(chosen->fourcc).c_str(),
                                                 fourccText(fmt.fmt.pix.pixelformat).c_str()));
  }
  if (granted->fourcc != chosen->fourcc) {
    appendNote(adjusted, formatText("driver replaced %s by %s", fourccText(chosen->fourcc).c_str(),
                                    fourccText(granted->fourcc).c_str()));
  }
  const int w = static_cast<int>(fmt.fmt.pix.width);
  const int h = static_cast<int>(fmt.fmt.pix.height);
  if (w <= 0 || h <= 0) {
    return Status(Errc::kInvalid, formatText("%s granted an empty size %dx%d", options_.device_path.c_str(), w, h));
  }
  if (w != config.width || h != config.height) {
    appendNote(adjusted, formatText("size %dx%d -> %dx%d", config.width, config.height, w, h));
  }
  const int min_line = w * granted->bytes_per_pixel;
  const int bpl = fmt.fmt.pix.bytesperline == 0 ? min_line : static_cast<int>(fmt.fmt.pix.bytesperline);
  if (bpl < min_line || bpl % granted->bytes_per_pixel != 0) {
    return Status(Errc::kInvalid,
                  formatText("%s reported bytesperline %d for %s width %d (needs >= %d)", options_.device_path.c_str(),
                             bpl, fourccText(granted->fourcc).c_str(), w, min_line));
  }
  const std::size_t needed = static_cast<std::size_t>(bpl) * static_cast<std::size_t>(h);
  if (fmt.fmt.pix.sizeimage != 0 && fmt.fmt.pix.sizeimage < needed) {
    return Status(Errc::kInvalid, formatText("%s reported sizeimage %u < bytesperline*height = %zu",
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
    appendNote(adjusted, formatText("%s has no frame-interval control; %.3g Hz left to the driver (%.3g Hz)",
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
    appendNote(adjusted, formatText("VIDIOC_S_PARM for %.3g Hz failed (%s); frame rate left at %.3g Hz", config.fps,
                                    errnoName(err), granted_fps_));
    config.fps = granted_fps_;
    return;
  }
  granted_fps_ = fpsOf(parm.parm.capture.timeperframe);
  if (std::abs(granted_fps_ - config.fps) > 1e-3 * config.fps) {
    appendNote(adjusted, formatText("frame rate %.3f Hz -> %.3f Hz", config.fps, granted_fps_));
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
      appendNote(adjusted,
                 formatText("%s has no V4L2_CID_EXPOSURE_ABSOLUTE; exposure left as is", options_.device_path.c_str()));
      config.exposure_us = 0.0;
    } else {
      v4l2_queryctrl qa{};
      if (query(V4L2_CID_EXPOSURE_AUTO, &qa)) {
        v4l2_control c{};
        c.id = V4L2_CID_EXPOSURE_AUTO;
        c.value = V4L2_EXPOSURE_MANUAL;
        if (xioctl(VIDIOC_S_CTRL, &c) < 0) {
          appendNote(adjusted, formatText("could not switch auto exposure off (%s)", errnoName(errno)));
        }
      }
      long granted = 0;
      // EXPOSURE_ABSOLUTE counts in 100 us units.
      const int err = setClamped(q, std::lround(config.exposure_us / 100.0), &granted);
      if (err != 0) {
        appendNote(adjusted, formatText("VIDIOC_S_CTRL exposure failed (%s); exposure left as is", errnoName(err)));
        config.exposure_us = 0.0;
      } else {
        const double granted_us = static_cast<double>(granted) * 100.0;
        if (std::abs(granted_us - config.exposure_us) > 0.01 * config.exposure_us + 1.0) {
          appendNote(adjusted, formatText("exposure %.0f us -> %.0f us", config.exposure_us, granted_us));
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
      appendNote(adjusted, formatText("%s has no gain control; gain left as is", options_.device_path.c_str()));
      config.gain_db = -1.0;
    } else if (options_.gain_db_per_unit <= 0.0) {
      appendNote(adjusted, "gain in dB needs V4l2Options::gain_db_per_unit for this sensor; gain left as is");
      config.gain_db = -1.0;
    } else {
      long granted = 0;
      const int err = setClamped(qg, std::lround(config.gain_db / options_.gain_db_per_unit), &granted);
      if (err != 0) {
        appendNote(adjusted, formatText("VIDIOC_S_CTRL gain failed (%s); gain left as is", errnoName(err)));
        config.gain_db = -1.0;
      } else {
        const double granted_db = static_cast<double>(granted) * options_.gain_db_per_unit;
        if (std::abs(granted_db - config.gain_db) > 0.5 * options_.gain_db_per_unit) {
          appendNote(adjusted, formatText("gain %.2f dB -> %.2f dB", config.gain_db, granted_db));
        }
        config.gain_db = granted_db;
        gain_db_ = static_cast<float>(granted_db);
      }
    }
  }
}

}  // namespace flyvo::hal
