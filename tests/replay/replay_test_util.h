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
#include "temp_dir.h"

namespace flyvo::test {

namespace fs = std::filesystem;

using testsupport::dataDir;
using testsupport::dataPath;

inline std::string eurocDir() { return dataPath("euroc_v1_01_easy_micro"); }
inline std::string kittiDir() { return dataPath("kitti_odometry_07_first160"); }
inline std::string uzhDir() { return dataPath("uzh_vamr_ex1_checkerboard_first400"); }

using testsupport::readFile;
using testsupport::writeFile;

// A fresh folder per test, with copies of the shared recordings in it.
class TempDirTest : public testsupport::TempDirTest {
 protected:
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
    writeFile(cam / "data.csv", csv);
    return root;
  }
};

}  // namespace flyvo::test
