#pragma once
// The recorded datasets (EuRoC, KITTI, UZH excerpts) the tests and benchmarks read. They live
// outside the repository: FLYVO_DATA_DIR in the environment names the folder, else the one
// CMake was configured with (FLYVO_DEFAULT_DATA_DIR, from the FLYVO_DATA_DIR cache entry).
//
// A test that needs a set starts with FLYVO_REQUIRE_DATA("set"): where the set is missing it
// is skipped, with a message naming the folder it looked in and how to point it elsewhere, the
// same way in every suite.

#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>

#ifndef FLYVO_DEFAULT_DATA_DIR
#error "FLYVO_DEFAULT_DATA_DIR must name the data folder (link flyvo::test_support)"
#endif

namespace flyvo::testsupport {

inline std::filesystem::path dataDir() {
  const char* env = std::getenv("FLYVO_DATA_DIR");
  return std::filesystem::path(env != nullptr && *env != '\0' ? env : FLYVO_DEFAULT_DATA_DIR);
}

// dataDir() / relative, as a string.
inline std::string dataPath(std::string_view relative) { return (dataDir() / relative).string(); }

// Empty when dataDir() / relative exists, else why the test cannot run.
inline std::string missingData(std::string_view relative) {
  const std::filesystem::path p = dataDir() / relative;
  std::error_code ec;
  if (std::filesystem::exists(p, ec)) return {};
  return "test data '" + std::string(relative) + "' not found in " + dataDir().string() +
         " (set FLYVO_DATA_DIR to the folder holding the shared datasets)";
}

}  // namespace flyvo::testsupport

// Skips the running test (from its body or its fixture's SetUp) when the data set is missing.
#define FLYVO_REQUIRE_DATA(relative)                                                       \
  if (const std::string flyvo_missing_data_ = ::flyvo::testsupport::missingData(relative); \
      !flyvo_missing_data_.empty())                                                        \
  GTEST_SKIP() << flyvo_missing_data_
