// The synthetic camera backend: configure/adjust, frames equal to the offline renderer's,
// drops reported as sequence gaps, buffers recycled, end of stream.

#include <gtest/gtest.h>

#include <algorithm>

#include "alloc_counter.h"
#include "flyvo/synth/synth_camera.h"

namespace flyvo::hal {
namespace {

synth::SequenceConfig config() {
  synth::SequenceConfig c;
  c.scenario = synth::ScenarioKind::kSurvey;
  c.duration_s = 0.1;  // 7 ticks
  c.drop_every = 3;    // ticks 2 and 5 are dropped
  c.read_noise_dn = 1.0;
  c.terrain.size_log2 = 10;
  return c;
}

TEST(SynthCamera, AdjustsToTheModelAndStreamsTheSequence) {
  SynthCamera cam(config());
  StreamConfig sc;
  sc.width = 640;
  sc.height = 480;
  sc.buffer_count = 2;
  const ConfigResult cr = cam.configure(sc);
  ASSERT_EQ(cr.status, ConfigStatus::kAdjusted) << cr.message;
  EXPECT_EQ(sc.width, 752);
  EXPECT_NE(cr.message.find("640x480"), std::string::npos) << cr.message;
  ASSERT_TRUE(cam.start());

  // The same frame the offline renderer makes for that tick.
  synth::SequenceConfig c = config();
  c.terrain.seed = c.seed;
  auto terrain = synth::Terrain::generate(c.terrain);
  ASSERT_TRUE(terrain);
  auto renderer = synth::Renderer::create(**terrain, c.camera);
  ASSERT_TRUE(renderer);
  const auto plan = synth::planFrames(c);
  Image8 expected(752, 480);

  std::vector<std::uint64_t> sequences;
  std::vector<std::uint32_t> dropped;
  FrameView held;
  bool holding = false;
  for (;;) {
    FrameView f;
    const DequeueResult r = cam.dequeue(0, &f);
    if (r == DequeueResult::kEndOfStream) break;
    ASSERT_EQ(r, DequeueResult::kFrame);
    sequences.push_back(f.meta.sequence);
    dropped.push_back(f.meta.dropped_before);
    const synth::FramePlan& p = plan[f.meta.sequence];
    EXPECT_EQ(f.meta.t_ns, p.t_ns);
    ASSERT_TRUE((*renderer)->render(cam.groundTruthTwc(f.meta.t_ns), synth::frameParams(c, p), expected.view()));
    EXPECT_TRUE(std::equal(expected.data(), expected.data() + 752 * 480, f.gray8.data)) << f.meta.sequence;
    // Hold one buffer: with two buffers, a second held frame would starve the camera.
    if (!holding) {
      held = f;
      holding = true;
      FrameView g;
      ASSERT_EQ(cam.dequeue(0, &g), DequeueResult::kFrame);
      FrameView h;
      EXPECT_EQ(cam.dequeue(0, &h), DequeueResult::kTimeout);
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
  synth::SequenceConfig c = config();
  c.duration_s = 0.2;  // 14 ticks; with drop_every 3, 10 frames
  SynthCamera cam(c);
  StreamConfig sc;
  sc.buffer_count = 3;
  ASSERT_NE(cam.configure(sc).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(cam.start());
  FrameView f;
  ASSERT_EQ(cam.dequeue(0, &f), DequeueResult::kFrame);  // warm-up
  cam.requeue(f);
  int frames = 0;
  std::uint32_t gaps = 0;
  const testsupport::AllocWatch watch;
  for (int i = 0; i < 8; ++i) {
    FrameView g;
    if (cam.dequeue(0, &g) != DequeueResult::kFrame) break;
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
  StreamConfig sc;
  sc.fps = -1.0;
  const ConfigResult cr = cam.configure(sc);
  EXPECT_EQ(cr.status, ConfigStatus::kInvalid);
  EXPECT_NE(cr.message.find("fps"), std::string::npos);
}

}  // namespace
}  // namespace flyvo::hal
