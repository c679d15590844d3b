#include "cli.h"

#include <cstdio>
#include <exception>
#include <new>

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

int runMain(const char* tool, int argc, char** argv, int (*run)(int, char**)) noexcept {
  try {
    return run(argc, argv);
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: error: out of memory\n", tool);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", tool, e.what());
  } catch (...) {
    std::fprintf(stderr, "%s: error: unknown exception\n", tool);
  }
  return kBadCommandLine;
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
