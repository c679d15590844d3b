// hal/common: pixel conversion, sequence unwrapping and drop counting, back-off, messages, the
// pacer (what it delivers when, not how fast).
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "flyvo/hal/backoff.h"
#include "flyvo/hal/camera.h"
#include "flyvo/hal/messages.h"
#include "flyvo/hal/paced_camera.h"
#include "flyvo/hal/pixel_convert.h"
#include "flyvo/hal/sequence_tracker.h"

namespace flyvo::hal {
namespace {

TEST(HalCommonConvert, Gray16DropsLowBitsForEachDepth) {
  const int w = 7, h = 3, stride = 9;  // padded source rows
  for (int bits : {10, 12, 16}) {
    std::vector<std::uint16_t> src(static_cast<std::size_t>(stride * h), 0xFFFF);
    const unsigned max = (1u << bits) - 1u;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        src[static_cast<std::size_t>(y * stride + x)] = static_cast<std::uint16_t>((x * 97u + y * 1031u) % (max + 1));
    std::vector<std::uint8_t> dst(static_cast<std::size_t>(w * h), 0);
    gray16ToGray8(src.data(), stride, w, h, bits, dst.data(), w);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const unsigned v = src[static_cast<std::size_t>(y * stride + x)];
        EXPECT_EQ(dst[static_cast<std::size_t>(y * w + x)], v >> (bits - 8))
            << "bits " << bits << " at " << x << "," << y;
      }
  }
}

TEST(HalCommonConvert, Gray16SaturatesStrayHighBits) {
  const std::uint16_t src[2] = {0x0FFF, 0xF000};  // 10-bit data with garbage above bit 9
  std::uint8_t dst[2] = {0, 0};
  gray16ToGray8(src, 2, 2, 1, 10, dst, 2);
  EXPECT_EQ(dst[0], 255);
  EXPECT_EQ(dst[1], 255);
}

TEST(HalCommonConvert, YuyvAndUyvyTakeLuma) {
  const int w = 4, h = 2, stride = 12;  // 8 bytes of pixels + 4 of padding per row
  std::vector<std::uint8_t> yuyv(static_cast<std::size_t>(stride * h), 0xEE), uyvy(yuyv.size(), 0xEE);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const auto luma = static_cast<std::uint8_t>(10 * x + 50 * y + 1);
      yuyv[static_cast<std::size_t>(y * stride + 2 * x)] = luma;
      yuyv[static_cast<std::size_t>(y * stride + 2 * x + 1)] = 200;
      uyvy[static_cast<std::size_t>(y * stride + 2 * x)] = 200;
      uyvy[static_cast<std::size_t>(y * stride + 2 * x + 1)] = luma;
    }
  std::uint8_t a[8], b[8];
  yuyvToGray8(yuyv.data(), stride, w, h, a, w);
  uyvyToGray8(uyvy.data(), stride, w, h, b, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      EXPECT_EQ(a[y * w + x], 10 * x + 50 * y + 1);
      EXPECT_EQ(b[y * w + x], 10 * x + 50 * y + 1);
    }
}

TEST(HalCommonConvert, CopyGray8HonoursStrides) {
  const std::uint8_t src[] = {1, 2, 3, 99, 4, 5, 6, 99};
  std::uint8_t dst[6] = {};
  copyGray8(src, 4, 3, 2, dst, 3);
  const std::uint8_t want[] = {1, 2, 3, 4, 5, 6};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(dst[i], want[i]);
}

TEST(HalCommonSequence, CountsGapsAndUnwraps32Bit) {
  SequenceTracker t(32, false);
  EXPECT_EQ(t.update(0xFFFFFFFDu).sequence, 0xFFFFFFFDu);
  auto s = t.update(0xFFFFFFFEu);
  EXPECT_EQ(s.dropped_before, 0u);
  s = t.update(1);  // 0xFFFFFFFF and 0 are missing
  EXPECT_EQ(s.sequence, 0x100000001ull);
  EXPECT_EQ(s.dropped_before, 2u);
  EXPECT_FALSE(s.restarted);
  s = t.update(2);
  EXPECT_EQ(s.sequence, 0x100000002ull);
  EXPECT_EQ(t.totalDropped(), 2u);
  EXPECT_EQ(t.framesSeen(), 4u);
}

TEST(HalCommonSequence, GigE16BitSkipsReservedZero) {
  SequenceTracker t(16, true);
  t.update(65534);
  auto s = t.update(65535);
  EXPECT_EQ(s.dropped_before, 0u);
  s = t.update(1);  // 65535 -> 1 is consecutive: id 0 is never used
  EXPECT_EQ(s.dropped_before, 0u);
  EXPECT_EQ(s.sequence, 65535u);
  s = t.update(4);
  EXPECT_EQ(s.dropped_before, 2u);
}

TEST(HalCommonSequence, JumpBackIsARestartNotAHugeDrop) {
  SequenceTracker t(32, false);
  t.update(1000);
  const auto s = t.update(3);
  EXPECT_TRUE(s.restarted);
  EXPECT_EQ(s.dropped_before, 0u);
  EXPECT_EQ(s.sequence, 1001u);
}

TEST(HalCommonSequence, RebaseContinuesAfterReconnect) {
  SequenceTracker t(32, false);
  t.update(10);
  t.update(11);
  t.rebase();
  auto s = t.update(0);
  EXPECT_EQ(s.sequence, 12u);
  EXPECT_TRUE(s.restarted);
  s = t.update(1);
  EXPECT_EQ(s.sequence, 13u);
  EXPECT_EQ(t.totalDropped(), 0u);
}

TEST(HalCommonBackoff, DoublesUpToTheCap) {
  Backoff b(100, 350);
  EXPECT_TRUE(b.due(0));
  b.failed(1000);
  EXPECT_FALSE(b.due(1099));
  EXPECT_TRUE(b.due(1100));
  b.failed(1100);
  EXPECT_EQ(b.nextAttemptNs(), 1300);
  b.failed(1300);
  EXPECT_EQ(b.nextAttemptNs(), 1300 + 350);
  b.failed(2000);
  EXPECT_EQ(b.nextAttemptNs(), 2350);
  EXPECT_EQ(b.attempts(), 4);
  b.reset();
  EXPECT_TRUE(b.due(0));
}

TEST(HalCommonFormat, NamesEveryFormat) {
  EXPECT_STREQ(pixelFormatName(PixelFormat::kGray8), "gray8");
  EXPECT_STREQ(pixelFormatName(PixelFormat::kGray16), "gray16");
  EXPECT_STREQ(pixelFormatName(PixelFormat::kYuyv), "yuyv");
  EXPECT_STREQ(pixelFormatName(PixelFormat::kUyvy), "uyvy");
}

TEST(HalCommonMessages, BufferCountClampIsNotedAndVerdictFollowsTheNotes) {
  StreamConfig config;
  config.buffer_count = 40;
  std::string notes;
  clampBufferCount(config, 4, 16, "test", &notes);
  EXPECT_EQ(config.buffer_count, 16);
  EXPECT_EQ(notes, "buffer_count 40 -> 16 (test backend uses 4..16)");
  clampBufferCount(config, 4, 16, "test", &notes);
  EXPECT_EQ(notes, "buffer_count 40 -> 16 (test backend uses 4..16)");
  EXPECT_EQ(adjustedOrValid(notes).status, ConfigStatus::kAdjusted);
  EXPECT_EQ(adjustedOrValid("").status, ConfigStatus::kValid);
}

// Frames as fast as they are asked, with given timestamps; counts what is out.
class ListCamera final : public Camera {
 public:
  explicit ListCamera(std::vector<std::int64_t> t_ns) : t_ns_(std::move(t_ns)) {}
  const char* backendName() const override { return "list"; }
  ConfigResult configure(StreamConfig&) override { return {ConfigStatus::kValid, ""}; }
  Status start() override {
    next_ = 0;
    return Status::ok();
  }
  void stop() override {}
  DequeueResult dequeue(std::int64_t, FrameView* frame) override {
    if (next_ >= t_ns_.size()) return DequeueResult::kEndOfStream;
    *frame = FrameView{};
    frame->meta.t_ns = t_ns_[next_];
    frame->meta.sequence = next_++;
    ++out;
    return DequeueResult::kFrame;
  }
  void requeue(const FrameView&) override { --out; }
  Status lastError() const override { return Status::ok(); }
  int out = 0;

 private:
  std::vector<std::int64_t> t_ns_;
  std::size_t next_ = 0;
};

constexpr std::int64_t kFarNs = 1'000'000'000'000;  // 1000 s: never due during a test

TEST(HalCommonPacer, FirstFrameAtOnceALaterOneHeldUntilDue) {
  ListCamera inner({5, 5 + kFarNs});
  PacedCamera paced(inner, 1.0);
  ASSERT_TRUE(paced.start().isOk());
  FrameView frame;
  ASSERT_EQ(paced.dequeue(0, &frame), DequeueResult::kFrame);
  EXPECT_EQ(frame.meta.sequence, 0u);
  paced.requeue(frame);
  EXPECT_EQ(paced.dequeue(0, &frame), DequeueResult::kTimeout);
  EXPECT_EQ(paced.dequeue(1'000'000, &frame), DequeueResult::kTimeout);
  EXPECT_EQ(inner.out, 1);  // held by the pacer
  paced.stop();
  EXPECT_EQ(inner.out, 0);  // handed back
  EXPECT_EQ(paced.lateFrames(), 0u);
}

TEST(HalCommonPacer, NegativeTimeoutWaitsForEveryFrameInOrder) {
  ListCamera inner({0, kFarNs, 2 * kFarNs});
  PacedCamera paced(inner, 1e12);  // 1000 s of recording per millisecond
  ASSERT_TRUE(paced.start().isOk());
  FrameView frame;
  for (std::uint64_t i = 0; i < 3; ++i) {
    ASSERT_EQ(paced.dequeue(-1, &frame), DequeueResult::kFrame);
    EXPECT_EQ(frame.meta.sequence, i);
    EXPECT_GT(frame.meta.t_received_ns, 0);
    paced.requeue(frame);
  }
  EXPECT_EQ(paced.dequeue(-1, &frame), DequeueResult::kEndOfStream);
}

}  // namespace
}  // namespace flyvo::hal
