#include "v4l2_formats.h"

#include <cstring>

namespace flyvo::hal {

const char* errnoName(int err) {
  const char* name = strerrorname_np(err);
  return name != nullptr ? name : "unknown errno";
}

std::string fourccText(std::uint32_t fourcc) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xFF);
    s[static_cast<std::size_t>(i)] = (c >= 32 && c < 127) ? c : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

const V4l2FormatTraits* v4l2FormatTraits(std::uint32_t fourcc) {
  for (const V4l2FormatTraits& t : kV4l2Formats) {
    if (t.fourcc == fourcc) return &t;
  }
  return nullptr;
}

}  // namespace flyvo::hal
