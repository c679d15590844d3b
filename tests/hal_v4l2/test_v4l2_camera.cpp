// The V4L2 backend against the fake device (ioctl semantics, fault injection), plus an
// optional run on a real /dev/video* node when the machine has one.
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <sys/stat.h>

#include <cstdlib>
#include <memory>
#include <ostream>
#include <string>
#include <type_traits>

#include "alloc_counter.h"
#include "fake_v4l2_device.h"
#include "flyvo/hal/v4l2/v4l2_camera.h"

namespace flyvo::hal {
namespace {

using testing::FakeControl;
using testing::FakeV4l2Config;
using testing::FakeV4l2Device;

// The fake never blocks (its poll answers at once), so this is never waited for; it is long so
// that no result depends on how fast the machine runs the test.
constexpr std::int64_t kTimeoutNs = 2'000'000'000;

static_assert(!std::is_copy_constructible_v<V4l2Camera>);
static_assert(!std::is_copy_assignable_v<V4l2Camera>);

FakeV4l2Config fakeWith(std::vector<std::uint32_t> formats) {
  FakeV4l2Config c;
  c.formats = std::move(formats);
  c.controls = {{V4L2_CID_EXPOSURE_ABSOLUTE, 1, 1000, 1, 100}, {V4L2_CID_GAIN, 0, 480, 1, 0}};
  return c;
}

V4l2Options optionsFor(FakeV4l2Device& fake, const FakeV4l2Config& c) {
  V4l2Options o;
  o.device_path = c.path;
  o.syscalls = &fake;
  o.reconnect_initial_ns = 1'000'000;  // 1 ms so the reconnect tests stay fast
  o.reconnect_max_ns = 8'000'000;
  return o;
}

StreamConfig vgaGray() {
  StreamConfig s;
  s.width = 640;
  s.height = 480;
  s.format = PixelFormat::kGray8;
  s.fps = 70.0;
  s.buffer_count = 4;
  return s;
}

// Expected 8-bit value of the fake's frame n at (x, y) for a source of `bits`.
std::uint8_t expected8(int x, int y, std::uint64_t n, int bits) {
  return static_cast<std::uint8_t>(FakeV4l2Device::sample(x, y, n, bits) >> (bits - 8));
}

TEST(HalV4l2Configure, ValidWhenDeviceGrantsEverything) {
  auto c = fakeWith({V4L2_PIX_FMT_GREY});
  FakeV4l2Device fake(c);
  V4l2Camera cam(optionsFor(fake, c));
  StreamConfig s = vgaGray();
  s.exposure_us = 5000.0;
  const ConfigResult r = cam.configure(s);
  EXPECT_EQ(r.status, ConfigStatus::kValid) << r.message;
  EXPECT_EQ(fake.width(), 640);
  EXPECT_EQ(fake.allocatedBuffers(), 4);
  EXPECT_EQ(fake.mappings(), 4);
  EXPECT_DOUBLE_EQ(fake.frameRate(), 70.0);
  EXPECT_DOUBLE_EQ(cam.grantedFps(), 70.0);
  EXPECT_EQ(fake.controlValue(V4L2_CID_EXPOSURE_ABSOLUTE), 50);  // 100 us units
  EXPECT_EQ(cam.driverName(), "flyvo-fake");
}

TEST(HalV4l2Configure, AdjustedSaysWhatChanged) {
  auto c = fakeWith({V4L2_PIX_FMT_YUYV});
  c.max_width = 320;
  c.max_height = 240;
  c.frame_rates = {30.0, 60.0};
  FakeV4l2Device fake(c);
  V4l2Camera cam(optionsFor(fake, c));
  StreamConfig s = vgaGray();
  s.buffer_count = 2;
  s.exposure_us = 500'000.0;  // beyond the control's 100 ms maximum
  const ConfigResult r = cam.configure(s);
  ASSERT_EQ(r.status, ConfigStatus::kAdjusted) << r.message;
  EXPECT_NE(r.message.find("buffer_count 2 -> 4"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("using YUYV"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("640x480 -> 320x240"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("70.000 Hz -> 60.000 Hz"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("exposure 500000 us -> 100000 us"), std::string::npos) << r.message;
  EXPECT_EQ(s.width, 320);
  EXPECT_EQ(s.height, 240);
  EXPECT_EQ(s.format, PixelFormat::kYuyv);
  EXPECT_DOUBLE_EQ(s.fps, 60.0);
  EXPECT_EQ(s.buffer_count, 4);
  EXPECT_DOUBLE_EQ(s.exposure_us, 100'000.0);
}

TEST(HalV4l2Configure, InvalidForAnUnsupportedFormatNamesWhatTheDeviceOffers) {
  auto c = fakeWith({V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_H264});
  FakeV4l2Device fake(c);
  V4l2Camera cam(optionsFor(fake, c));
  StreamConfig s = vgaGray();
  const ConfigResult r = cam.configure(s);
  ASSERT_EQ(r.status, ConfigStatus::kInvalid);
  EXPECT_NE(r.message.find(c.path), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("MJPG, H264"), std::string::npos) << r.message;
  EXPECT_FALSE(cam.start().isOk());
}

TEST(HalV4l2Configure, InvalidWhenSFmtFailsWithEinval) {
  auto c = fakeWith({V4L2_PIX_FMT_GREY});
  FakeV4l2Device fake(c);
  V4l2Camera cam(optionsFor(fake, c));
  fake.failNext(VIDIOC_S_FMT, EINVAL);
  StreamConfig s = vgaGray();
  const ConfigResult r = cam.configure(s);
  ASSERT_EQ(r.status, ConfigStatus::kInvalid);
  EXPECT_NE(r.message.find("VIDIOC_S_FMT"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("EINVAL"), std::string::npos) << r.message;
  // The device is fine afterwards: configuring again works.
  s = vgaGray();
  EXPECT_EQ(cam.configure(s).status, ConfigStatus::kValid);
}

TEST(HalV4l2Configure, MissingNodeIsNotFound) {
  auto c = fakeWith({V4L2_PIX_FMT_GREY});
  FakeV4l2Device fake(c);
  V4l2Options o = optionsFor(fake, c);
  o.device_path = "/dev/video-missing";
  V4l2Camera cam(o);
  const Status s = cam.open();
  EXPECT_EQ(s.code(), Errc::kNotFound);
  EXPECT_NE(s.message().find("/dev/video-missing"), std::string::npos);
}

TEST(HalV4l2Configure, NoFrameIntervalOrGainControlIsAdjustedNotFatal) {
  auto c = fakeWith({V4L2_PIX_FMT_GREY});
  c.has_frame_interval = false;
  c.controls.clear();
  FakeV4l2Device fake(c);
  V4l2Camera cam(optionsFor(fake, c));
  StreamConfig s = vgaGray();
  s.gain_db = 6.0;
  s.exposure_us = 2000.0;
  const ConfigResult r = cam.configure(s);
  ASSERT_EQ(r.status, ConfigStatus::kAdjusted) << r.message;
  EXPECT_NE(r.message.find("no frame-interval control"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("no V4L2_CID_EXPOSURE_ABSOLUTE"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("no gain control"), std::string::npos) << r.message;
  EXPECT_LT(s.gain_db, 0.0);
  ASSERT_TRUE(cam.start().isOk());
}

TEST(HalV4l2Configure, GainInDbUsesTheConfiguredScale) {
  auto c = fakeWith({V4L2_PIX_FMT_GREY});
  FakeV4l2Device fake(c);
  V4l2Options o = optionsFor(fake, c);
  o.gain_db_per_unit = 0.1;
  V4l2Camera cam(o);
  StreamConfig s = vgaGray();
  s.gain_db = 12.0;
  ASSERT_EQ(cam.configure(s).status, ConfigStatus::kValid);
  EXPECT_EQ(fake.controlValue(V4L2_CID_GAIN), 120);
  ASSERT_TRUE(cam.start().isOk());
  FrameView f;
  ASSERT_EQ(cam.dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  EXPECT_FLOAT_EQ(f.meta.gain_db, 12.0f);
  cam.requeue(f);
}

TEST(HalV4l2Configure, NonMonotonicTimestampsAreReplacedAndReported) {
  auto c = fakeWith({V4L2_PIX_FMT_GREY});
  c.timestamp_flags = V4L2_BUF_FLAG_TIMESTAMP_COPY;
  FakeV4l2Device fake(c);
  V4l2Camera cam(optionsFor(fake, c));
  StreamConfig s = vgaGray();
  const ConfigResult r = cam.configure(s);
  ASSERT_EQ(r.status, ConfigStatus::kAdjusted);
  EXPECT_NE(r.message.find("not CLOCK_MONOTONIC"), std::string::npos) << r.message;
  ASSERT_TRUE(cam.start().isOk());
  FrameView f;
  ASSERT_EQ(cam.dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  EXPECT_EQ(f.meta.t_ns, f.meta.t_received_ns);
  EXPECT_EQ(cam.stats().non_monotonic_timestamps, 1u);
  cam.requeue(f);
}

// Streams every supported source format and checks the delivered pixels against the fake's
// pattern, including padded lines.
struct FormatCase {
  std::uint32_t fourcc;
  PixelFormat format;
  bool deliver_gray8;
  int bits;
};

// Printed into the ctest name: say what it is rather than dump the struct's padding bytes.
void PrintTo(const FormatCase& c, std::ostream* os) {
  *os << pixelFormatName(c.format) << " " << c.bits << " bit" << (c.deliver_gray8 ? " as gray8" : " kept 16 bit");
}

class HalV4l2Formats : public ::testing::TestWithParam<FormatCase> {};

TEST_P(HalV4l2Formats, DeliversTheRightPixels) {
  const FormatCase fc = GetParam();
  auto c = fakeWith({fc.fourcc});
  c.line_padding = 64;
  FakeV4l2Device fake(c);
  V4l2Camera cam(optionsFor(fake, c));
  StreamConfig s = vgaGray();
  s.width = 64;
  s.height = 24;
  s.format = fc.format;
  s.deliver_gray8 = fc.deliver_gray8;
  const ConfigResult r = cam.configure(s);
  ASSERT_EQ(r.status, ConfigStatus::kValid) << r.message;
  ASSERT_TRUE(cam.start().isOk());
  const bool want16 = fc.format == PixelFormat::kGray16;
  for (std::uint64_t n = 0; n < 6; ++n) {
    FrameView f;
    ASSERT_EQ(cam.dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
    EXPECT_EQ(f.meta.sequence, n);
    if (fc.deliver_gray8) {
      ASSERT_FALSE(f.gray8.empty());
      ASSERT_EQ(f.gray8.width, 64);
      ASSERT_EQ(f.gray8.height, 24);
      int bad = 0;
      for (int y = 0; y < 24; ++y)
        for (int x = 0; x < 64; ++x) bad += f.gray8.at(x, y) != expected8(x, y, n, fc.bits);
      EXPECT_EQ(bad, 0) << "frame " << n;
    } else {
      EXPECT_TRUE(f.gray8.empty());
    }
    if (want16) {
      ASSERT_FALSE(f.gray16.empty());
      int bad = 0;
      for (int y = 0; y < 24; ++y)
        for (int x = 0; x < 64; ++x) bad += f.gray16.at(x, y) != FakeV4l2Device::sample(x, y, n, fc.bits);
      EXPECT_EQ(bad, 0) << "frame " << n;
    } else {
      EXPECT_TRUE(f.gray16.empty());
    }
    cam.requeue(f);
  }
}

INSTANTIATE_TEST_SUITE_P(HalV4l2, HalV4l2Formats,
                         ::testing::Values(FormatCase{V4L2_PIX_FMT_GREY, PixelFormat::kGray8, true, 8},
                                           FormatCase{V4L2_PIX_FMT_Y10, PixelFormat::kGray16, true, 10},
                                           FormatCase{V4L2_PIX_FMT_Y10, PixelFormat::kGray16, false, 10},
                                           FormatCase{V4L2_PIX_FMT_Y12, PixelFormat::kGray16, true, 12},
                                           FormatCase{V4L2_PIX_FMT_Y16, PixelFormat::kGray16, true, 16},
                                           FormatCase{V4L2_PIX_FMT_YUYV, PixelFormat::kYuyv, true, 8},
                                           FormatCase{V4L2_PIX_FMT_UYVY, PixelFormat::kUyvy, true, 8}),
                         [](const ::testing::TestParamInfo<FormatCase>& param_info) {
                           std::string name;
                           for (int i = 0; i < 4; ++i) {
                             const char c = static_cast<char>((param_info.param.fourcc >> (8 * i)) & 0xFF);
                             if (c != ' ') name += c;
                           }
                           return name + (param_info.param.deliver_gray8 ? "_as_gray8" : "_kept_16bit");
                         });

class HalV4l2Stream : public ::testing::Test {
 protected:
  void SetUp() override {
    config_ = fakeWith({V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y10});
    fake_ = std::make_unique<FakeV4l2Device>(config_);
  }
  void startCamera(StreamConfig s = vgaGray()) {
    cam_ = std::make_unique<V4l2Camera>(optionsFor(*fake_, config_));
    const ConfigResult r = cam_->configure(s);
    ASSERT_NE(r.status, ConfigStatus::kInvalid) << r.message;
    ASSERT_TRUE(cam_->start().isOk());
  }
  FakeV4l2Config config_;
  std::unique_ptr<FakeV4l2Device> fake_;
  std::unique_ptr<V4l2Camera> cam_;
};

TEST_F(HalV4l2Stream, RecyclesFixedBuffersWithoutAllocating) {
  StreamConfig s = vgaGray();
  s.format = PixelFormat::kGray16;  // Y10 reduced to 8 bit: the conversion path too
  startCamera(s);
  constexpr int kFrames = 300;
  int seen_index[V4l2Camera::kMaxBuffers] = {};
  int frames = 0, bad_index = 0, out_of_order = 0;
  std::int64_t last_t = -1;
  const long before = static_cast<long>(flyvo::testsupport::processAllocs().allocations);
  for (int i = 0; i < kFrames; ++i) {
    FrameView f;
    if (cam_->dequeue(kTimeoutNs, &f) != DequeueResult::kFrame) break;
    ++frames;
    if (f.meta.buffer_index < 0 || f.meta.buffer_index >= 4) {
      ++bad_index;
    } else {
      ++seen_index[f.meta.buffer_index];
    }
    out_of_order += f.meta.t_ns <= last_t;
    last_t = f.meta.t_ns;
    cam_->requeue(f);
  }
  const long allocations = static_cast<long>(flyvo::testsupport::processAllocs().allocations) - before;
  EXPECT_EQ(frames, kFrames);
  EXPECT_EQ(allocations, 0) << "the frame loop allocated";
  EXPECT_EQ(bad_index, 0);
  EXPECT_EQ(out_of_order, 0);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(seen_index[i], kFrames / 4) << "buffer " << i;
  EXPECT_EQ(cam_->stats().frames, static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(cam_->stats().dropped, 0u);
}

TEST_F(HalV4l2Stream, TimestampIsTheDriversMonotonicStamp) {
  startCamera();
  FrameView f;
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  EXPECT_EQ(f.meta.t_ns, fake_->lastTimestampNs());
  EXPECT_GE(f.meta.t_received_ns, f.meta.t_ns);
  cam_->requeue(f);
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  EXPECT_EQ(f.meta.t_ns, fake_->lastTimestampNs());
  cam_->requeue(f);
}

TEST_F(HalV4l2Stream, HoldingEveryBufferTimesOutThenRecovers) {
  startCamera();
  FrameView held[4];
  for (auto& f : held) ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  FrameView extra;
  EXPECT_EQ(cam_->dequeue(kTimeoutNs, &extra), DequeueResult::kTimeout);
  EXPECT_EQ(cam_->stats().timeouts, 1u);
  cam_->requeue(held[2]);
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &extra), DequeueResult::kFrame);
  EXPECT_EQ(extra.meta.buffer_index, held[2].meta.buffer_index);
  // The held views still point at their own pixels.
  EXPECT_EQ(held[0].gray8.at(5, 5), expected8(5, 5, held[0].meta.sequence, 8));
  cam_->requeue(extra);
  cam_->requeue(held[0]);
  cam_->requeue(held[1]);
  cam_->requeue(held[3]);
}

TEST_F(HalV4l2Stream, RequeueOfABufferNotHeldIsReported) {
  startCamera();
  FrameView f;
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  cam_->requeue(f);
  EXPECT_TRUE(cam_->lastError().isOk());
  cam_->requeue(f);  // twice
  EXPECT_EQ(cam_->lastError().code(), Errc::kInvalid);
  EXPECT_NE(cam_->lastError().message().find("not dequeued"), std::string::npos);
}

TEST_F(HalV4l2Stream, EagainBurstIsAbsorbed) {
  startCamera();
  fake_->eagainBurst(5);
  FrameView f;
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  EXPECT_EQ(cam_->stats().eagain, 5u);
  EXPECT_EQ(f.meta.sequence, 0u);
  cam_->requeue(f);
}

TEST_F(HalV4l2Stream, SequenceGapIsCountedAsDrops) {
  startCamera();
  fake_->skipSequenceAt(10, 3);
  std::uint32_t dropped_at_10 = 0, dropped_elsewhere = 0;
  std::uint64_t last_sequence = 0;
  for (int i = 0; i < 20; ++i) {
    FrameView f;
    ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
    (i == 10 ? dropped_at_10 : dropped_elsewhere) += f.meta.dropped_before;
    last_sequence = f.meta.sequence;
    cam_->requeue(f);
  }
  EXPECT_EQ(dropped_at_10, 3u);
  EXPECT_EQ(dropped_elsewhere, 0u);
  EXPECT_EQ(last_sequence, 22u);
  EXPECT_EQ(cam_->stats().dropped, 3u);
}

TEST_F(HalV4l2Stream, SequenceUnwrapsPast32Bits) {
  config_.first_sequence = 0xFFFFFFFEu;
  fake_ = std::make_unique<FakeV4l2Device>(config_);
  startCamera();
  std::uint64_t seq[4];
  for (auto& q : seq) {
    FrameView f;
    ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
    q = f.meta.sequence;
    EXPECT_EQ(f.meta.dropped_before, 0u);
    cam_->requeue(f);
  }
  EXPECT_EQ(seq[0], 0xFFFFFFFEull);
  EXPECT_EQ(seq[3], 0x100000001ull);
}

TEST_F(HalV4l2Stream, ErrorBufferIsSkippedAndShowsAsAGap) {
  startCamera();
  fake_->errorBufferAt(3);
  std::uint64_t sequences[6];
  std::uint32_t dropped = 0;
  for (auto& q : sequences) {
    FrameView f;
    ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
    q = f.meta.sequence;
    dropped += f.meta.dropped_before;
    cam_->requeue(f);
  }
  EXPECT_EQ(sequences[2], 2u);
  EXPECT_EQ(sequences[3], 4u);
  EXPECT_EQ(dropped, 1u);
  EXPECT_EQ(cam_->stats().error_buffers, 1u);
}

TEST_F(HalV4l2Stream, EnodevMidStreamDisconnectsThenReconnects) {
  startCamera();
  fake_->unplugAtFrame(5);
  DequeueResult r = DequeueResult::kFrame;
  int frames = 0;
  for (int i = 0; i < 10 && r == DequeueResult::kFrame; ++i) {
    FrameView f;
    r = cam_->dequeue(kTimeoutNs, &f);
    if (r == DequeueResult::kFrame) {
      ++frames;
      cam_->requeue(f);
    }
  }
  ASSERT_EQ(r, DequeueResult::kDisconnected);
  EXPECT_EQ(frames, 5);
  const Status err = cam_->lastError();
  EXPECT_EQ(err.code(), Errc::kDisconnected);
  EXPECT_NE(err.message().find("ENODEV"), std::string::npos) << err.message();
  EXPECT_NE(err.message().find(config_.path), std::string::npos) << err.message();
  EXPECT_NE(err.message().find("VIDIOC_DQBUF"), std::string::npos) << err.message();

  // While the node is gone every call returns promptly with kDisconnected.
  for (int i = 0; i < 5; ++i) {
    FrameView f;
    EXPECT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kDisconnected);
  }
  EXPECT_GE(cam_->stats().reconnect_attempts, 2u);
  EXPECT_EQ(fake_->mappings(), 0) << "buffers of the dead device were not unmapped";
  EXPECT_EQ(fake_->openFds(), 0) << "the dead device's fd was not closed";

  fake_->replug();
  FrameView f;
  r = DequeueResult::kDisconnected;
  for (int i = 0; i < 20 && r != DequeueResult::kFrame; ++i) r = cam_->dequeue(kTimeoutNs, &f);
  ASSERT_EQ(r, DequeueResult::kFrame) << cam_->lastError().toString();
  EXPECT_EQ(cam_->stats().reconnects, 1u);
  EXPECT_EQ(f.meta.sequence, 5u) << "sequence continues across the reconnect";
  EXPECT_EQ(f.meta.dropped_before, 0u);
  cam_->requeue(f);
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  EXPECT_EQ(f.meta.sequence, 6u);
  cam_->requeue(f);
}

TEST_F(HalV4l2Stream, NoReconnectWhileAFrameIsStillBorrowed) {
  startCamera();
  FrameView held;
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &held), DequeueResult::kFrame);
  fake_->unplug();
  FrameView f;
  EXPECT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kDisconnected);
  fake_->replug();
  EXPECT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kDisconnected);
  EXPECT_EQ(fake_->mappings(), 4) << "a borrowed buffer must stay mapped";
  EXPECT_EQ(held.gray8.at(1, 1), expected8(1, 1, 0, 8));
  cam_->requeue(held);
  DequeueResult r = DequeueResult::kDisconnected;
  for (int i = 0; i < 20 && r != DequeueResult::kFrame; ++i) r = cam_->dequeue(kTimeoutNs, &f);
  ASSERT_EQ(r, DequeueResult::kFrame);
  cam_->requeue(f);
}

TEST_F(HalV4l2Stream, OtherDqbufErrorsAreReportedNotFatal) {
  startCamera();
  fake_->failNext(VIDIOC_DQBUF, EIO);
  FrameView f;
  EXPECT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kError);
  EXPECT_NE(cam_->lastError().message().find("EIO"), std::string::npos);
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  cam_->requeue(f);
}

TEST_F(HalV4l2Stream, StopStartAndTeardownReleaseEverything) {
  startCamera();
  FrameView f;
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  cam_->stop();
  EXPECT_FALSE(fake_->streaming());
  cam_->requeue(f);
  StreamConfig again = vgaGray();
  EXPECT_EQ(cam_->configure(again).status, ConfigStatus::kValid);
  ASSERT_TRUE(cam_->start().isOk());
  EXPECT_EQ(fake_->queued(), 4);
  ASSERT_EQ(cam_->dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  cam_->requeue(f);
  cam_.reset();
  EXPECT_EQ(fake_->mappings(), 0);
  EXPECT_EQ(fake_->openFds(), 0);
}

TEST_F(HalV4l2Stream, ConfigureWhileStreamingIsInvalid) {
  startCamera();
  StreamConfig s = vgaGray();
  const ConfigResult r = cam_->configure(s);
  EXPECT_EQ(r.status, ConfigStatus::kInvalid);
  EXPECT_NE(r.message.find("stop()"), std::string::npos);
}

// A real capture node, when this machine has one.
TEST(HalV4l2RealDevice, CapturesFramesWhenPresent) {
  const char* env = std::getenv("FLYVO_V4L2_DEVICE");
  const std::string path = env != nullptr ? env : "/dev/video0";
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) GTEST_SKIP() << "no " << path << " on this machine";
  V4l2Options o;
  o.device_path = path;
  V4l2Camera cam(o);
  StreamConfig s;
  const ConfigResult r = cam.configure(s);
  if (r.status == ConfigStatus::kInvalid)
    GTEST_SKIP() << path << " cannot stream a format flyvo handles: " << r.message;
  ASSERT_TRUE(cam.start().isOk()) << cam.lastError().toString();
  int frames = 0;
  for (int i = 0; i < 30; ++i) {
    FrameView f;
    const DequeueResult d = cam.dequeue(2'000'000'000, &f);
    ASSERT_EQ(d, DequeueResult::kFrame) << cam.lastError().toString();
    EXPECT_FALSE(f.gray8.empty());
    ++frames;
    cam.requeue(f);
  }
  EXPECT_EQ(frames, 30);
}

}  // namespace
}  // namespace flyvo::hal
