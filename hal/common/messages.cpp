#include "flyvo/hal/messages.h"

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <utility>

namespace flyvo::hal {

std::string formatText(const char* fmt, ...) {
  char buf[768];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

void appendNote(std::string* notes, const std::string& note) {
  if (!notes->empty()) *notes += "; ";
  *notes += note;
}

ConfigResult adjustedOrValid(std::string notes) {
  if (notes.empty()) return {ConfigStatus::kValid, ""};
  return {ConfigStatus::kAdjusted, std::move(notes)};
}

void clampBufferCount(StreamConfig& config, int min_count, int max_count, const char* backend, std::string* notes) {
  if (config.buffer_count >= min_count && config.buffer_count <= max_count) return;
  const int wanted = config.buffer_count;
  config.buffer_count = std::clamp(config.buffer_count, min_count, max_count);
  appendNote(notes, formatText("buffer_count %d -> %d (%s backend uses %d..%d)", wanted, config.buffer_count, backend,
                               min_count, max_count));
}

}  // namespace flyvo::hal
