// The Aravis backend against Aravis's in-process fake camera: no network, fast.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <type_traits>

#include "alloc_counter.h"
#include "flyvo/hal/aravis/aravis_camera.h"

namespace flyvo::hal {
namespace {

static_assert(!std::is_copy_constructible_v<AravisCamera>);
static_assert(!std::is_copy_assignable_v<AravisCamera>);

constexpr std::int64_t kTimeoutNs = 5'000'000'000;

AravisOptions fakeOptions() {
  AravisOptions o;
  o.in_process_fake = true;
  return o;
}

StreamConfig mono8(double fps = 200.0) {
  StreamConfig s;
  s.width = 640;
  s.height = 480;
  s.format = PixelFormat::kGray8;
  s.fps = fps;
  s.buffer_count = 6;
  s.exposure_us = 2000.0;
  return s;
}

TEST(HalAravisFake, ConfigureIsValidForWhatTheCameraCanDo) {
  AravisCamera cam(fakeOptions());
  StreamConfig s = mono8(70.0);
  const ConfigResult r = cam.configure(s);
  EXPECT_EQ(r.status, ConfigStatus::kValid) << r.message;
  EXPECT_NEAR(s.fps, 70.0, 0.07);
  EXPECT_NEAR(s.exposure_us, 2000.0, 1.0);
  const auto formats = cam.pixelFormats();
  EXPECT_NE(std::find(formats.begin(), formats.end(), "Mono16"), formats.end());
}

TEST(HalAravisFake, AdjustedNamesTheChanges) {
  AravisCamera cam(fakeOptions());
  StreamConfig s = mono8();
  s.width = 5000;
  s.format = PixelFormat::kYuyv;
  s.buffer_count = 1;
  const ConfigResult r = cam.configure(s);
  ASSERT_EQ(r.status, ConfigStatus::kAdjusted) << r.message;
  EXPECT_NE(r.message.find("using Mono8"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("buffer_count 1 -> 4"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("ROI 5000x480+0+0 -> "), std::string::npos) << r.message;
  EXPECT_LT(s.width, 5000);
  EXPECT_EQ(s.format, PixelFormat::kGray8);
}

TEST(HalAravisFake, InvalidSizeIsRejected) {
  AravisCamera cam(fakeOptions());
  StreamConfig s = mono8();
  s.height = 0;
  const ConfigResult r = cam.configure(s);
  EXPECT_EQ(r.status, ConfigStatus::kInvalid);
  EXPECT_NE(r.message.find("0"), std::string::npos);
  EXPECT_FALSE(cam.start().isOk());
}

// The fake's frame ids start at 65401, so 150 frames cross the 16-bit wrap (65535 -> 1).
TEST(HalAravisFake, StreamsAcrossTheFrameIdWrapWithoutDropsOrAllocations) {
  AravisCamera cam(fakeOptions());
  StreamConfig s = mono8();
  ASSERT_NE(cam.configure(s).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(cam.start().isOk());
  constexpr int kFrames = 150;
  int frames = 0, bad_index = 0, non_consecutive = 0, bad_time = 0;
  std::uint32_t dropped = 0;
  std::uint64_t first = 0, last = 0;
  std::int64_t last_t = 0;
  const long before = static_cast<long>(flyvo::testsupport::processAllocs().allocations);
  for (int i = 0; i < kFrames; ++i) {
    FrameView f;
    if (cam.dequeue(kTimeoutNs, &f) != DequeueResult::kFrame) break;
    if (frames == 0) first = f.meta.sequence;
    if (frames > 0 && f.meta.sequence != last + 1) ++non_consecutive;
    last = f.meta.sequence;
    dropped += f.meta.dropped_before;
    bad_index += f.meta.buffer_index < 0 || f.meta.buffer_index >= s.buffer_count;
    bad_time += f.meta.t_ns <= last_t || f.meta.t_ns > f.meta.t_received_ns;
    last_t = f.meta.t_ns;
    ++frames;
    cam.requeue(f);
  }
  const long allocations = static_cast<long>(flyvo::testsupport::processAllocs().allocations) - before;
  ASSERT_EQ(frames, kFrames) << cam.lastError().toString();
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(non_consecutive, 0);
  EXPECT_EQ(dropped, 0u);
  EXPECT_EQ(bad_index, 0);
  EXPECT_EQ(bad_time, 0);
  EXPECT_EQ(last - first, static_cast<std::uint64_t>(kFrames - 1));
  EXPECT_LT(first, 65535u);
  EXPECT_GT(last, 65535u) << "the run did not cross the 16-bit wrap";
  EXPECT_EQ(cam.stats().dropped, 0u);
}

TEST(HalAravisFake, Mono16IsKeptAndReducedConsistently) {
  AravisCamera cam(fakeOptions());
  StreamConfig s = mono8();
  s.format = PixelFormat::kGray16;
  s.deliver_gray8 = true;
  ASSERT_EQ(cam.configure(s).status, ConfigStatus::kValid);
  ASSERT_TRUE(cam.start().isOk());
  FrameView f;
  ASSERT_EQ(cam.dequeue(kTimeoutNs, &f), DequeueResult::kFrame) << cam.lastError().toString();
  ASSERT_FALSE(f.gray16.empty());
  ASSERT_FALSE(f.gray8.empty());
  int mismatches = 0;
  std::uint16_t lo = 0xFFFF, hi = 0;
  for (int y = 0; y < f.gray16.height; ++y)
    for (int x = 0; x < f.gray16.width; ++x) {
      const std::uint16_t v = f.gray16.at(x, y);
      lo = std::min(lo, v);
      hi = std::max(hi, v);
      mismatches += f.gray8.at(x, y) != (v >> 8);
    }
  EXPECT_EQ(mismatches, 0);
  EXPECT_LT(lo, hi) << "the fake's ramp should not be flat";
  cam.requeue(f);
}

TEST(HalAravisFake, StopStartKeepsTheBufferPool) {
  AravisCamera cam(fakeOptions());
  StreamConfig s = mono8();
  ASSERT_NE(cam.configure(s).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(cam.start().isOk());
  FrameView held;
  ASSERT_EQ(cam.dequeue(kTimeoutNs, &held), DequeueResult::kFrame);
  cam.stop();
  cam.requeue(held);
  ASSERT_TRUE(cam.start().isOk());
  for (int i = 0; i < 20; ++i) {
    FrameView f;
    ASSERT_EQ(cam.dequeue(kTimeoutNs, &f), DequeueResult::kFrame) << "frame " << i;
    cam.requeue(f);
  }
}

TEST(HalAravisFake, DoubleRequeueIsReported) {
  AravisCamera cam(fakeOptions());
  StreamConfig s = mono8();
  ASSERT_NE(cam.configure(s).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(cam.start().isOk());
  FrameView f;
  ASSERT_EQ(cam.dequeue(kTimeoutNs, &f), DequeueResult::kFrame);
  cam.requeue(f);
  cam.requeue(f);
  EXPECT_EQ(cam.lastError().code(), Errc::kInvalid);
  EXPECT_NE(cam.lastError().message().find("not dequeued"), std::string::npos);
}

TEST(HalAravisFake, ConfigureWhileStreamingIsInvalid) {
  AravisCamera cam(fakeOptions());
  StreamConfig s = mono8();
  ASSERT_NE(cam.configure(s).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(cam.start().isOk());
  StreamConfig again = mono8();
  EXPECT_EQ(cam.configure(again).status, ConfigStatus::kInvalid);
}

}  // namespace
}  // namespace flyvo::hal
