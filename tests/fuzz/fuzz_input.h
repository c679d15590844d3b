#pragma once
// What the harnesses share: an input split into the files of a layout, and a scratch folder
// (one per fuzzing process, removed at exit) that the readers under test open them from.
//
// An input holds several files separated by a line "%%" (the corpus files stay readable and a
// mutation can move bytes from one file to another).

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

namespace flyvo::fuzz {

namespace fs = std::filesystem;

inline constexpr std::string_view kFileSeparator = "\n%%\n";

// The parts of an input, at most `max_parts` (the last takes the rest).
inline std::vector<std::string_view> splitInput(const std::uint8_t* data, std::size_t size, std::size_t max_parts) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> parts;
  while (parts.size() + 1 < max_parts) {
    const std::size_t at = rest.find(kFileSeparator);
    if (at == std::string_view::npos) break;
    parts.push_back(rest.substr(0, at));
    rest.remove_prefix(at + kFileSeparator.size());
  }
  parts.push_back(rest);
  return parts;
}

// Writes `content` to `path`, creating its folder.
inline void writeFile(const fs::path& path, std::string_view content) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(content.data(), static_cast<std::streamsize>(content.size()));
}

// Part i of `parts` into `path`, or no file at all when the input has fewer parts.
inline void writePart(const std::vector<std::string_view>& parts, std::size_t i, const fs::path& path) {
  if (i < parts.size()) {
    writeFile(path, parts[i]);
  } else {
    std::error_code ec;
    fs::remove(path, ec);
  }
}

// The process's scratch folder under TMPDIR (or /tmp), made on first use and removed at a
// normal exit. Kept in a plain array: the exit handler runs after static objects are gone.
inline const fs::path& scratchDir() {
  static char name[4096];
  static const fs::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    const std::string pattern = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/flyvo-fuzz-XXXXXX";
    if (pattern.size() >= sizeof(name)) std::abort();
    pattern.copy(name, pattern.size());
    if (mkdtemp(name) == nullptr) std::abort();
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(fs::path(name), ec);
    });
    return fs::path(name);
  }();
  return dir;
}

}  // namespace flyvo::fuzz
