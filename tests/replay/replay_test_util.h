#pragma once
// Helpers for the replay tests: where the shared data is, a per-test temporary folder, and a
// small EuRoC dataset built from a few real frames (so bad-input tests can break it).

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <unistd.h>
#include "data.h"

namespace flyvo::test {

namespace fs = std::filesystem;

using testsupport::dataDir;
using testsupport::dataPath;

inline std::string eurocDir() { return dataPath("euroc_v1_01_easy_micro"); }
inline std::string kittiDir() { return dataPath("kitti_odometry_07_first160"); }
inline std::string uzhDir() { return dataPath("uzh_vamr_ex1_checkerboard_first400"); }

inline std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline void spit(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

// A fresh folder per test, removed afterwards.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("flyvo_replay_" + std::string(info->test_suite_name()) + "_" +
                                        std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Copies the first `count` frames of the shared EuRoC excerpt (images, data.csv lines and
  // sensor.yaml) into <dir_>/<name>; returns the root and the frame file paths.
  fs::path makeEurocCopy(const std::string& name, int count, std::vector<fs::path>* pngs = nullptr) {
    const fs::path src = fs::path(eurocDir()) / "mav0" / "cam0";
    const fs::path root = dir_ / name;
    const fs::path cam = root / "mav0" / "cam0";
    fs::create_directories(cam / "data");
    fs::copy_file(src / "sensor.yaml", cam / "sensor.yaml");
    std::ifstream in(src / "data.csv");
    std::string line;
    std::string csv;
    std::getline(in, line);
    csv += line + "\n";
    for (int i = 0; i < count && std::getline(in, line); ++i) {
      csv += line + "\n";
      const std::string file = line.substr(line.find(',') + 1);
      fs::copy_file(src / "data" / file, cam / "data" / file);
      if (pngs != nullptr) pngs->push_back(cam / "data" / file);
    }
    spit(cam / "data.csv", csv);
    return root;
  }

  fs::path dir_;
};

}  // namespace flyvo::test
