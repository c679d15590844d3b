#pragma once
// Runs a tool's command line for the end-to-end tests and keeps its exit status and output.
#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace flyvo::hal::testsupport {

struct ToolRun {
  int rc = -1;         // exit status, -1 when it did not exit normally (or could not start)
  std::string output;  // stdout and stderr
};

inline ToolRun runCommand(const std::string& command) {
  ToolRun r;
  FILE* p = popen((command + " 2>&1").c_str(), "r");
  if (p == nullptr) return r;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p) != nullptr) r.output += buf;
  const int status = pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace flyvo::hal::testsupport
