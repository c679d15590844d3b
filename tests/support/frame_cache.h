#pragma once
// Rendered test frames shared between the test processes of one build tree.
//
// ctest runs every gtest case in a process of its own, so a fixture that renders its frames
// in SetUpTestSuite renders them once per case. Under qemu that render is most of the cost,
// so there the first process keeps the frames in a file and the others read them back, under
// a lock. The renderers are deterministic, so each process gets the very bytes it would
// render itself. The file is redone when the test binary (which links the renderer) is newer.

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <vector>

#include "flyvo/core/image.h"

namespace flyvo::testsupport {

// Fills `frames` (each already of its final size) from `dir`, or calls `render` to fill them
// and writes them there for the next process. False when the lock cannot be taken or the file
// cannot be read (then the caller renders for itself).
inline bool readOrRenderFrames(const std::filesystem::path& dir, std::vector<Image8>* frames,
                               const std::function<void()>& render) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  const int lock = ::open((dir / "lock").c_str(), O_RDWR | O_CREAT, 0644);
  if (lock < 0 || ::flock(lock, LOCK_EX) != 0) {
    if (lock >= 0) ::close(lock);
    return false;
  }
  const fs::path file = dir / "frames.raw";
  std::uintmax_t want_bytes = 0;
  for (const Image8& image : *frames) want_bytes += static_cast<std::uintmax_t>(image.width()) * image.height();
  const bool fresh = fs::exists(file, ec) && fs::file_size(file, ec) == want_bytes &&
                     fs::last_write_time(file, ec) >= fs::last_write_time("/proc/self/exe", ec);
  bool ok = true;
  if (fresh) {
    std::ifstream in(file, std::ios::binary);
    for (Image8& image : *frames) {
      in.read(reinterpret_cast<char*>(image.data()), static_cast<std::streamsize>(image.width()) * image.height());
    }
    ok = static_cast<bool>(in);
  } else {
    render();
    const fs::path tmp = dir / "frames.raw.tmp";
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      for (const Image8& image : *frames) {
        out.write(reinterpret_cast<const char*>(image.data()), static_cast<std::streamsize>(image.width()) * image.height());
      }
    }
    fs::rename(tmp, file, ec);  // a failed write only costs the next process a render
  }
  ::flock(lock, LOCK_UN);
  ::close(lock);
  return ok;
}

}  // namespace flyvo::testsupport
