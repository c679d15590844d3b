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

// A block of bytes of its final size, to be filled from the cache or by the render.
struct CacheBlock {
  char* data;
  std::size_t bytes;
};

// Fills `blocks` from `dir`, or calls `render` to fill them and writes them there for the next
// process. False when the lock cannot be taken or the file cannot be read (then the caller
// renders for itself).
inline bool readOrRenderBlocks(const std::filesystem::path& dir, const std::vector<CacheBlock>& blocks,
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
  for (const CacheBlock& b : blocks) want_bytes += b.bytes;
  const bool fresh = fs::exists(file, ec) && fs::file_size(file, ec) == want_bytes &&
                     fs::last_write_time(file, ec) >= fs::last_write_time("/proc/self/exe", ec);
  bool ok = true;
  if (fresh) {
    std::ifstream in(file, std::ios::binary);
    for (const CacheBlock& b : blocks) in.read(b.data, static_cast<std::streamsize>(b.bytes));
    ok = static_cast<bool>(in);
  } else {
    render();
    const fs::path tmp = dir / "frames.raw.tmp";
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      for (const CacheBlock& b : blocks) out.write(b.data, static_cast<std::streamsize>(b.bytes));
    }
    fs::rename(tmp, file, ec);  // a failed write only costs the next process a render
  }
  ::flock(lock, LOCK_UN);
  ::close(lock);
  return ok;
}

// Each image's pixels (the image already of its final size) as one block.
template <class Pixel>
inline void appendBlocks(std::vector<ImageT<Pixel>>* images, std::vector<CacheBlock>* blocks) {
  for (ImageT<Pixel>& image : *images) {
    blocks->push_back(CacheBlock{reinterpret_cast<char*>(image.data()),
                                 static_cast<std::size_t>(image.width()) * image.height() * sizeof(Pixel)});
  }
}

// readOrRenderBlocks over frames, each already of its final size.
inline bool readOrRenderFrames(const std::filesystem::path& dir, std::vector<Image8>* frames,
                               const std::function<void()>& render) {
  std::vector<CacheBlock> blocks;
  appendBlocks(frames, &blocks);
  return readOrRenderBlocks(dir, blocks, render);
}

}  // namespace flyvo::testsupport
