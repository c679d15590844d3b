// The replay camera: configure() verdicts, a full free-running pass, buffer recycling, and
// replay paced by hal::PacedCamera (what is delivered when, not how fast).

#include <gtest/gtest.h>

#include <cstring>

#include "data.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/hal/paced_camera.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/hal/replay/replay_camera.h"
#include "replay_test_util.h"

namespace flyvo::hal {
namespace {

namespace fs = std::filesystem;

Dataset openOrDie(const std::string& path, const DatasetOptions& options = {}) {
  Result<Dataset> d = openDataset(path, options);
  EXPECT_TRUE(d.isOk()) << d.status().toString();
  return d.isOk() ? std::move(*d) : Dataset{};
}

TEST(ReplayCameraTest, ConfigureAdjustsToTheDataset) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  ReplayCamera camera(openOrDie(test::kittiDir()));
  StreamConfig config;  // 752x480 at 70 Hz, 4 buffers
  config.buffer_count = 1;
  config.format = PixelFormat::kGray16;
  const ConfigResult r = camera.configure(config);
  EXPECT_EQ(r.status, ConfigStatus::kAdjusted);
  EXPECT_EQ(config.width, 1226);
  EXPECT_EQ(config.height, 370);
  EXPECT_EQ(config.format, PixelFormat::kGray8);
  EXPECT_EQ(config.buffer_count, ReplayCamera::kMinBuffers);
  EXPECT_NEAR(config.fps, camera.dataset().rate_hz, 1e-9);
  EXPECT_NE(r.message.find("1226x370"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("buffer_count"), std::string::npos) << r.message;

  // Configuring again with what it gave back is valid.
  const ConfigResult again = camera.configure(config);
  EXPECT_EQ(again.status, ConfigStatus::kValid) << again.message;
}

TEST(ReplayCameraTest, ConfigureRefusesWhatItCannotReplay) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  ReplayCamera empty{Dataset{}};
  StreamConfig config;
  const ConfigResult r = empty.configure(config);
  EXPECT_EQ(r.status, ConfigStatus::kInvalid);
  EXPECT_NE(r.message.find("no frames"), std::string::npos) << r.message;

  ReplayOptions options;
  options.first_frame = 1000;
  ReplayCamera past_end(openOrDie(test::eurocDir()), options);
  const ConfigResult r2 = past_end.configure(config);
  EXPECT_EQ(r2.status, ConfigStatus::kInvalid);
  EXPECT_NE(r2.message.find("first_frame"), std::string::npos) << r2.message;

  FrameView frame;
  EXPECT_EQ(past_end.dequeue(0, &frame), DequeueResult::kError);
  EXPECT_FALSE(past_end.start().isOk());
}

TEST(ReplayCameraTest, FreeRunningReplayDeliversEveryFrameInOrderThenEndOfStream) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  Dataset dataset = openOrDie(test::eurocDir());
  const std::vector<DatasetFrame> frames = dataset.frames;
  Image8 expected;
  ASSERT_TRUE(loadFrame(dataset, 94, &expected).isOk());
  ReplayCamera camera(std::move(dataset));
  StreamConfig config;
  config.fps = 20.0;
  EXPECT_EQ(camera.configure(config).status, ConfigStatus::kValid);
  ASSERT_TRUE(camera.start().isOk());
  FrameView frame;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(camera.dequeue(0, &frame), DequeueResult::kFrame) << i << ": " << camera.lastError().toString();
    EXPECT_EQ(frame.meta.sequence, i);
    EXPECT_EQ(frame.meta.t_ns, frames[i].t_ns);
    EXPECT_EQ(frame.meta.dropped_before, 0u);
    EXPECT_EQ(frame.gray8.width, 752);
    EXPECT_EQ(frame.gray8.height, 480);
    EXPECT_TRUE(frame.gray16.empty());
    if (i == 94) {
      EXPECT_EQ(0, std::memcmp(frame.gray8.data, expected.data(), 752 * 480));
    }
    camera.requeue(frame);
  }
  EXPECT_EQ(camera.dequeue(0, &frame), DequeueResult::kEndOfStream);
  EXPECT_EQ(camera.dequeue(0, &frame), DequeueResult::kEndOfStream);
  EXPECT_EQ(camera.stats().delivered, 95u);
  EXPECT_EQ(camera.stats().skipped, 0u);

  // start() rewinds.
  camera.stop();
  ASSERT_TRUE(camera.start().isOk());
  ASSERT_EQ(camera.dequeue(0, &frame), DequeueResult::kFrame);
  EXPECT_EQ(frame.meta.sequence, 0u);
  camera.requeue(frame);
}

TEST(ReplayCameraTest, BuffersAreFixedAndRecycled) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  ReplayOptions options;
  options.first_frame = 10;
  options.max_frames = 20;
  ReplayCamera camera(openOrDie(test::eurocDir()), options);
  StreamConfig config;
  config.buffer_count = 3;
  ASSERT_NE(camera.configure(config).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(camera.start().isOk());
  FrameView held[3];
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(camera.dequeue(0, &held[i]), DequeueResult::kFrame);
    EXPECT_EQ(held[i].meta.sequence, 10u + static_cast<unsigned>(i));
  }
  EXPECT_EQ(held[0].meta.dropped_before, 0u);  // the range starts at first_frame
  EXPECT_NE(held[0].gray8.data, held[1].gray8.data);
  EXPECT_NE(held[1].gray8.data, held[2].gray8.data);
  // All buffers borrowed: no frame until one comes back, and none is lost meanwhile.
  FrameView frame;
  EXPECT_EQ(camera.dequeue(1'000'000, &frame), DequeueResult::kTimeout);
  EXPECT_EQ(camera.lastError().code(), Errc::kTimeout);
  camera.requeue(held[1]);
  ASSERT_EQ(camera.dequeue(0, &frame), DequeueResult::kFrame);
  EXPECT_EQ(frame.meta.sequence, 13u);
  EXPECT_EQ(frame.meta.dropped_before, 0u);
  EXPECT_EQ(frame.meta.buffer_index, held[1].meta.buffer_index);
  EXPECT_EQ(frame.gray8.data, held[1].gray8.data);
  camera.requeue(frame);
  camera.requeue(held[0]);
  camera.requeue(held[2]);
  std::size_t count = 4;
  while (camera.dequeue(0, &frame) == DequeueResult::kFrame) {
    ++count;
    camera.requeue(frame);
  }
  EXPECT_EQ(count, 20u);  // max_frames
  EXPECT_EQ(camera.lastError().code(), Errc::kEndOfStream);
}

TEST(ReplayCameraTest, RefusesToReconfigureOrRestartWhileAFrameIsBorrowed) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  ReplayCamera camera(openOrDie(test::eurocDir()));
  StreamConfig config;
  ASSERT_NE(camera.configure(config).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(camera.start().isOk());
  EXPECT_EQ(camera.dequeue(0, nullptr), DequeueResult::kError);
  FrameView frame;
  ASSERT_EQ(camera.dequeue(0, &frame), DequeueResult::kFrame);
  camera.stop();
  const ConfigResult r = camera.configure(config);
  EXPECT_EQ(r.status, ConfigStatus::kInvalid);
  EXPECT_NE(r.message.find("still dequeued"), std::string::npos) << r.message;
  EXPECT_FALSE(camera.start().isOk());
  camera.requeue(frame);
  EXPECT_NE(camera.configure(config).status, ConfigStatus::kInvalid);
  EXPECT_TRUE(camera.start().isOk());
}

// An image list whose frames are 1000 s apart: in paced mode the second frame cannot be due
// during the test, whatever the machine's load.
class ReplayPaced : public test::TempDirTest {
 protected:
  fs::path makeList() {
    const fs::path src = fs::path(test::eurocDir()) / "mav0" / "cam0" / "data";
    fs::create_directories(dir_ / "img");
    fs::copy_file(src / "1403715273262142976.png", dir_ / "img" / "a.png");
    fs::copy_file(src / "1403715273312143104.png", dir_ / "img" / "b.png");
    fs::copy_file(src / "1403715273362142976.png", dir_ / "img" / "c.png");
    test::writeFile(dir_ / "list.txt", "# t image\n0 img/a.png\n1000.0 img/b.png\n2000000000000 img/c.png\n");
    CameraCalibration calib;
    calib.camera.width = 752;
    calib.camera.height = 480;
    calib.camera.fx = calib.camera.fy = 450.0;
    calib.camera.cx = 376.0;
    calib.camera.cy = 240.0;
    EXPECT_TRUE(saveCameraYaml((dir_ / "camera.yaml").string(), calib).isOk());
    return dir_ / "list.txt";
  }
};

TEST_F(ReplayPaced, HoldsAFrameUntilItIsDue) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  Dataset dataset = openOrDie(makeList().string());
  ASSERT_EQ(dataset.format, DatasetFormat::kImageList);
  ASSERT_EQ(dataset.frames.size(), 3u);
  EXPECT_EQ(dataset.frames[1].t_ns, 1000000000000);  // "1000.0" is seconds, "2000000000000" ns
  EXPECT_EQ(dataset.frames[2].t_ns, 2000000000000);
  ReplayCamera replay(std::move(dataset));
  PacedCamera camera(replay, 1.0);
  StreamConfig config;
  ASSERT_NE(camera.configure(config).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(camera.start().isOk());
  FrameView frame;
  ASSERT_EQ(camera.dequeue(0, &frame), DequeueResult::kFrame);  // the first frame is due at start
  EXPECT_EQ(frame.meta.sequence, 0u);
  camera.requeue(frame);
  EXPECT_EQ(camera.dequeue(0, &frame), DequeueResult::kTimeout);
  EXPECT_EQ(camera.dequeue(1'000'000, &frame), DequeueResult::kTimeout);
  camera.stop();
  // The frame held back is the replay's again: a restart starts from the first frame.
  ASSERT_TRUE(camera.start().isOk());
  ASSERT_EQ(camera.dequeue(0, &frame), DequeueResult::kFrame);
  EXPECT_EQ(frame.meta.sequence, 0u);
  camera.requeue(frame);
  camera.stop();
}

TEST_F(ReplayPaced, FastPacingDeliversEveryFrameInOrder) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  ReplayCamera replay(openOrDie(makeList().string()));
  PacedCamera camera(replay, 1e9);  // 1000 s of recording per microsecond
  StreamConfig config;
  ASSERT_NE(camera.configure(config).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(camera.start().isOk());
  FrameView frame;
  for (std::uint64_t i = 0; i < 3; ++i) {
    ASSERT_EQ(camera.dequeue(-1, &frame), DequeueResult::kFrame);
    EXPECT_EQ(frame.meta.sequence, i);
    camera.requeue(frame);
  }
  EXPECT_EQ(camera.dequeue(-1, &frame), DequeueResult::kEndOfStream);
}

}  // namespace
}  // namespace flyvo::hal
