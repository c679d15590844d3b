// The synthetic camera backend: configure/adjust, frames equal to the offline renderer's,
// drops reported as sequence gaps, buffers recycled, end of stream.

#include <gtest/gtest.h>

#include <algorithm>

#include "alloc_counter.h"
#include "flyvo/synth/synth_camera.h"

namespace flyvo::synth {
namespace {

SequenceConfig config() {
  SequenceConfig c;
  c.scenario = ScenarioKind::kSurvey;
  c.duration_s = 0.1;  // 7 ticks
  c.drop_every = 3;    // ticks 2 and 5 are dropped
  c.read_noise_dn = 1.0;
  c.terrain.size_log2 = 10;
  return c;
}

TEST(SynthCamera, AdjustsToTheModelAndStreamsTheSequence) {
  SynthCamera cam(config());
  hal::StreamConfig sc;
  sc.width = 640;
  sc.height = 480;
  sc.buffer_count = 2;
  const hal::ConfigResult cr = cam.configure(sc);
  ASSERT_EQ(cr.status, hal::ConfigStatus::kAdjusted) << cr.message;
  EXPECT_EQ(sc.width, 752);
  EXPECT_NE(cr.message.find("640x480"), std::string::npos) << cr.message;
  ASSERT_TRUE(cam.start());

  // The same frame the offline renderer makes for that tick.
  SequenceConfig c = config();
  c.terrain.seed = c.seed;
  auto terrain = Terrain::generate(c.terrain);
  ASSERT_TRUE(terrain);
  auto renderer = Renderer::create(**terrain, c.camera);
  ASSERT_TRUE(renderer);
  const auto plan = planFrames(c);
  Image8 expected(752, 480);

  std::vector<std::uint64_t> sequences;
  std::vector<std::uint32_t> dropped;
  hal::FrameView held;
  bool holding = false;
  for (;;) {
    hal::FrameView f;
    const hal::DequeueResult r = cam.dequeue(0, &f);
    if (r == hal::DequeueResult::kEndOfStream) break;
    ASSERT_EQ(r, hal::DequeueResult::kFrame);
    sequences.push_back(f.meta.sequence);
    dropped.push_back(f.meta.dropped_before);
    const FramePlan& p = plan[f.meta.sequence];
    EXPECT_EQ(f.meta.t_ns, p.t_ns);
    ASSERT_TRUE((*renderer)->render(cam.groundTruthTwc(f.meta.t_ns), frameParams(c, p), expected.view()));
    EXPECT_TRUE(std::equal(expected.data(), expected.data() + 752 * 480, f.gray8.data)) << f.meta.sequence;
    // Hold one buffer: with two buffers, a second held frame would starve the camera.
    if (!holding) {
      held = f;
      holding = true;
      hal::FrameView g;
      ASSERT_EQ(cam.dequeue(0, &g), hal::DequeueResult::kFrame);
      hal::FrameView h;
      EXPECT_EQ(cam.dequeue(0, &h), hal::DequeueResult::kTimeout);
      sequences.push_back(g.meta.sequence);
      dropped.push_back(g.meta.dropped_before);
      cam.requeue(g);
      cam.requeue(held);
      continue;
    }
    cam.requeue(f);
  }
  EXPECT_EQ(sequences, (std::vector<std::uint64_t>{0, 1, 3, 4, 6}));
  EXPECT_EQ(dropped, (std::vector<std::uint32_t>{0, 0, 1, 0, 1}));
}

// The capture loop's half of the zero-allocation rule: after configure() and start(), rendering
// into a free buffer, handing it out and taking it back allocate nothing, dropped ticks
// included.
TEST(SynthCamera, DequeueRequeueLoopAllocatesNothing) {
  SequenceConfig c = config();
  c.duration_s = 0.2;  // 14 ticks; with drop_every 3, 10 frames
  SynthCamera cam(c);
  hal::StreamConfig sc;
  sc.buffer_count = 3;
  ASSERT_NE(cam.configure(sc).status, hal::ConfigStatus::kInvalid);
  ASSERT_TRUE(cam.start());
  hal::FrameView f;
  ASSERT_EQ(cam.dequeue(0, &f), hal::DequeueResult::kFrame);  // warm-up
  cam.requeue(f);
  int frames = 0;
  std::uint32_t gaps = 0;
  const testsupport::AllocWatch watch;
  for (int i = 0; i < 8; ++i) {
    hal::FrameView g;
    if (cam.dequeue(0, &g) != hal::DequeueResult::kFrame) break;
    ++frames;
    gaps += g.meta.dropped_before;
    cam.requeue(g);
  }
  const std::uint64_t allocations = watch.allocations();
  EXPECT_EQ(frames, 8);
  EXPECT_GE(gaps, 2u) << "the loop should have crossed dropped ticks";
  EXPECT_EQ(allocations, 0u);
}

TEST(SynthCamera, RejectsBadRateAndStartBeforeConfigure) {
  SynthCamera cam(config());
  EXPECT_FALSE(cam.start());
  hal::StreamConfig sc;
  sc.fps = -1.0;
  const hal::ConfigResult cr = cam.configure(sc);
  EXPECT_EQ(cr.status, hal::ConfigStatus::kInvalid);
  EXPECT_NE(cr.message.find("fps"), std::string::npos);
}

}  // namespace
}  // namespace flyvo::synth
