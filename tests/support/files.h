#pragma once
// Whole files in and out, for tests that write inputs and read outputs.

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace flyvo::testsupport {

// The bytes of `path`; empty when it cannot be read.
inline std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Writes `text` to `path` (its folders created, the file replaced); returns the path.
inline std::string writeFile(const std::filesystem::path& path, const std::string& text) {
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
  return path.string();
}

}  // namespace flyvo::testsupport
