#pragma once
// Scratch folders for tests. Each is named after the running test and the process id, so the
// one-process-per-case runs of ctest -j, and other build trees on the same machine, never share
// one. TempDirTest keeps its folder when the test fails, for a look at what it wrote.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <string_view>

#include "files.h"

namespace flyvo::testsupport {

// <gtest TempDir>/flyvo_<suite>.<test>_<pid>[_<name>], removed if it exists and not created (for code
// that must create its output folder itself).
inline std::filesystem::path scratchPath(std::string_view name = {}) {
  std::string leaf = "flyvo_";
  if (const auto* info = ::testing::UnitTest::GetInstance()->current_test_info()) {
    leaf.append(info->test_suite_name()).append(".").append(info->name());
  }
  leaf.append("_").append(std::to_string(::getpid()));
  if (!name.empty()) leaf.append("_").append(name);
  for (char& c : leaf) {
    if (c == '/') c = '_';  // parametrised names carry slashes
  }
  const std::filesystem::path p = std::filesystem::path(::testing::TempDir()) / leaf;
  std::filesystem::remove_all(p);
  return p;
}

// scratchPath(name), created empty.
inline std::filesystem::path scratchDir(std::string_view name = {}) {
  std::filesystem::path p = scratchPath(name);
  std::filesystem::create_directories(p);
  return p;
}

// A fresh folder dir_ per test.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = scratchDir(); }
  void TearDown() override {
    if (!dir_.empty() && !HasFailure()) std::filesystem::remove_all(dir_);
  }
  // Writes dir_ / name; returns its path.
  std::string write(const std::string& name, const std::string& text) { return writeFile(dir_ / name, text); }

  std::filesystem::path dir_;
};

}  // namespace flyvo::testsupport
