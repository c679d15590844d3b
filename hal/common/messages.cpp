#include "flyvo/hal/messages.h"

#include <cstdarg>
#include <cstdio>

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

}  // namespace flyvo::hal
