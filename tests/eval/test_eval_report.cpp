// The report writers: file contents, NaN handling, and errors for unwritable paths.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "eval_test_util.h"
#include "flyvo/eval/eval.h"
#include "temp_dir.h"

namespace flyvo::eval {
namespace {

namespace fs = std::filesystem;

class EvalReport : public testsupport::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    // A helix estimate 0.3 m off in x from pose 100 on: a known error, visible in the top view.
    const Trajectory gt = testing::helix(300);
    Trajectory est = gt;
    for (std::size_t i = 100; i < est.size(); ++i) est[i].T_w_c.translation().x() += 0.3;
    EvalOptions opt;
    opt.alignment.mode = AlignMode::kNone;
    Result<Metrics> m = evaluate(est, gt, opt);
    ASSERT_TRUE(m.isOk()) << m.status().toString();
    metrics_ = *m;
  }
  Metrics metrics_;
};

TEST_F(EvalReport, JsonHasTheNumbersAndNullForNaN) {
  Metrics m = metrics_;
  m.scale_drift_percent = std::nan("");
  const fs::path path = dir_ / "metrics.json";
  ASSERT_TRUE(writeMetricsJson(m, path.string()).isOk());
  const std::string json = testsupport::readFile(path);
  EXPECT_NE(json.find("\"frames\": 300,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"matched\": 300,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"mode\": \"none\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"scale_drift_percent\": null,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"ate_max_m\": 0.3,"), std::string::npos) << json;
  EXPECT_EQ(json.find("nan"), std::string::npos) << json;
  EXPECT_EQ(json.find("inf"), std::string::npos) << json;
}

TEST_F(EvalReport, CsvHasOneRowPerMatchedPose) {
  const fs::path path = dir_ / "errors.csv";
  ASSERT_TRUE(writeErrorsCsv(metrics_, path.string()).isOk());
  std::ifstream in(path);
  std::string line;
  int rows = -1;  // header
  int high = 0;
  while (std::getline(in, line)) {
    ++rows;
    if (rows == 0) continue;
    std::stringstream ss(line);
    std::string field;
    for (int i = 0; i < 3; ++i) std::getline(ss, field, ',');
    if (field == "0.3") ++high;  // the position error column
  }
  EXPECT_EQ(rows, 300);
  EXPECT_EQ(high, 200);
}

TEST_F(EvalReport, PlotIsAReadablePng) {
  const fs::path path = dir_ / "plot.png";
  ASSERT_TRUE(writePlotPng(metrics_, path.string()).isOk());
  const cv::Mat img = cv::imread(path.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 1700);
  // Something was drawn in both colours of the top view (estimate orange, truth dark grey).
  int orange = 0;
  int dark = 0;
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < 850; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      if (p == cv::Vec3b(30, 110, 230)) ++orange;
      if (p == cv::Vec3b(40, 40, 40)) ++dark;
    }
  }
  EXPECT_GT(orange, 500);
  EXPECT_GT(dark, 500);
}

TEST_F(EvalReport, UnwritablePathsAreNamed) {
  const std::string bad = (dir_ / "missing_folder" / "x.json").string();
  const Status s = writeMetricsJson(metrics_, bad);
  ASSERT_FALSE(s.isOk());
  EXPECT_EQ(s.code(), Errc::kIo);
  EXPECT_NE(s.message().find(bad), std::string::npos) << s.message();
  const std::string bad_csv = (dir_ / "missing_folder" / "x.csv").string();
  EXPECT_FALSE(writeErrorsCsv(metrics_, bad_csv).isOk());
  const std::string bad_png = (dir_ / "missing_folder" / "x.png").string();
  const Status p = writePlotPng(metrics_, bad_png);
  ASSERT_FALSE(p.isOk());
  EXPECT_NE(p.message().find(bad_png), std::string::npos) << p.message();
  EXPECT_FALSE(writePlotPng(Metrics{}, (dir_ / "empty.png").string()).isOk());
}

TEST_F(EvalReport, WriteReportsCreatesTheFolderAndAllThreeFiles) {
  const fs::path out = dir_ / "a" / "b";
  const Status s = writeReports(metrics_, out.string());
  ASSERT_TRUE(s.isOk()) << s.toString();
  for (const char* name : {"metrics.json", "errors.csv", "plot.png"}) {
    EXPECT_GT(fs::file_size(out / name), 100u) << name;
  }
  // A plain file where the folder should be is reported, not crashed on.
  std::ofstream(dir_ / "file").put('x');
  const Status bad = writeReports(metrics_, (dir_ / "file" / "sub").string());
  ASSERT_FALSE(bad.isOk());
  EXPECT_NE(bad.message().find("file/sub"), std::string::npos) << bad.message();
}

TEST_F(EvalReport, SummaryQuotesTheMetrics) {
  const std::string s = summary(metrics_);
  EXPECT_NE(s.find("Matched 300 of 300"), std::string::npos) << s;
  EXPECT_NE(s.find("No alignment"), std::string::npos) << s;
  EXPECT_NE(s.find("max 0.3000"), std::string::npos) << s;
}

}  // namespace
}  // namespace flyvo::eval
