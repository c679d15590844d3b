// flyvo-capture end to end: records from Aravis's in-process fake camera into an EuRoC folder
// and reads it back; bad devices and mismatched calibrations fail with a clear message.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "binary_command.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/io/text_parse.h"
#include "temp_dir.h"
#include "tool_run.h"

namespace {

using CaptureRun = flyvo::hal::testsupport::ToolRun;

// Under ThreadSanitizer the tool carries the Aravis and GLib suppressions itself (the backend's
// __tsan_default_suppressions); GDAL, loaded by OpenCV, needs one more.
std::string sanitizerEnv() {
#if defined(__SANITIZE_THREAD__)
  const std::string supp = ::testing::TempDir() + "/flyvo_capture_tsan.supp";
  if (FILE* f = std::fopen(supp.c_str(), "w")) {
    // OpenCV's PNG path loads GDAL, whose own mutex order TSan flags.
    std::fputs("deadlock:libgdal\n", f);
    std::fclose(f);
  }
  // Appended, so the options the run was given (halt_on_error, log_path) still hold.
  const char* inherited = std::getenv("TSAN_OPTIONS");
  return "TSAN_OPTIONS='" + std::string(inherited != nullptr ? inherited : "") + ":suppressions=" + supp + "' ";
#else
  return "";
#endif
}

CaptureRun runCapture(const std::string& args) {
  return flyvo::hal::testsupport::runCommand(sanitizerEnv() + flyvo::testsupport::binaryCommand(FLYVO_CAPTURE_BIN) +
                                             " " + args);
}

TEST(HalCaptureTool, RecordsAnEurocFolderFromTheAravisFake) {
  const std::string out = flyvo::testsupport::scratchPath("flyvo_capture_fake").string();
  const CaptureRun r = runCapture("record --backend aravis-fake --out '" + out +
                                  "' --uncalibrated --frames 25 --width 320 --height 240 --fps 100 --exposure-us 3000");
  ASSERT_EQ(r.rc, 0) << r.output;
  EXPECT_NE(r.output.find("recorded 25 frames"), std::string::npos) << r.output;

  auto csv = flyvo::io::readTextFile(out + "/mav0/cam0/data.csv");
  ASSERT_TRUE(csv.isOk()) << csv.status().toString();
  ASSERT_EQ(csv->data.size(), 25u);
  std::int64_t last = 0;
  for (const auto& line : csv->data) {
    const auto comma = line.text.find(',');
    ASSERT_NE(comma, std::string::npos) << line.text;
    std::int64_t t = 0;
    ASSERT_TRUE(flyvo::io::parseInt64(line.text.substr(0, comma), &t)) << line.text;
    EXPECT_GT(t, last) << "timestamps must increase";
    last = t;
    EXPECT_TRUE(std::filesystem::exists(out + "/mav0/cam0/data/" + line.text.substr(comma + 1))) << line.text;
  }
  auto calib = flyvo::loadEurocSensorYaml(out + "/mav0/cam0/sensor.yaml");
  ASSERT_TRUE(calib.isOk()) << calib.status().toString();
  EXPECT_EQ(calib->camera.width, 320);
  EXPECT_EQ(calib->camera.height, 240);
  EXPECT_NEAR(calib->rate_hz, 100.0, 0.5);
}

TEST(HalCaptureTool, CalibrationOfAnotherSizeIsRefused) {
  const std::string dir = flyvo::testsupport::scratchPath("flyvo_capture_calib").string();
  std::filesystem::create_directories(dir);
  flyvo::CameraCalibration c;
  c.camera.width = 752;
  c.camera.height = 480;
  c.camera.fx = c.camera.fy = 450.0;
  c.camera.cx = 376.0;
  c.camera.cy = 240.0;
  ASSERT_TRUE(flyvo::saveCameraYaml(dir + "/cam.yaml", c).isOk());
  const CaptureRun r = runCapture("record --backend aravis-fake --out '" + dir + "/out' --calib '" + dir +
                                  "/cam.yaml' --frames 5 --width 320 --height 240");
  EXPECT_EQ(r.rc, 1) << r.output;
  EXPECT_NE(r.output.find("cam.yaml"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("752"), std::string::npos) << r.output;
}

TEST(HalCaptureTool, MissingV4l2NodeIsNamed) {
  const CaptureRun r =
      runCapture("record --backend v4l2 --device /dev/video-flyvo-none --out '" +
                 flyvo::testsupport::scratchPath("flyvo_capture_none").string() + "' --uncalibrated --frames 5");
  EXPECT_EQ(r.rc, 1) << r.output;
  EXPECT_NE(r.output.find("/dev/video-flyvo-none"), std::string::npos) << r.output;
}

TEST(HalCaptureTool, BadCommandLineIsExitTwo) {
  EXPECT_EQ(runCapture("record --backend aravis-fake --out x").rc, 2);  // no calibration choice
  EXPECT_EQ(runCapture("record --backend aravis-fake --out x --uncalibrated --frames 0").rc, 2);
  EXPECT_EQ(runCapture("frobnicate").rc, 2);
}

}  // namespace
