#include "cli.h"

#include <cstdio>

namespace flyvo::app {

bool isHelp(std::string_view arg) { return arg == "-h" || arg == "--help"; }

int printUsage(const char* usage) {
  std::fputs(usage, stdout);
  return 0;
}

int fail(const char* tool, const std::string& message, int code) {
  std::fprintf(stderr, "%s: %s\n", tool, message.c_str());
  return code;
}

bool setTextFlag(std::string_view flag, const std::string& value,
                 std::initializer_list<std::pair<std::string_view, std::string*>> fields) {
  for (const auto& [name, field] : fields) {
    if (flag == name) {
      *field = value;
      return true;
    }
  }
  return false;
}

}  // namespace flyvo::app
