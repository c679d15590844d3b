#pragma once
// The shell command that starts one of flyvo's own binaries from a test.
//
// In a cross build the tests themselves run under CMAKE_CROSSCOMPILING_EMULATOR (qemu-aarch64
// -L <sysroot>), but a process they start through std::system or popen is a host process: the
// shell is the host's, and an aarch64 binary exec'd by it fails with "Exec format error"
// unless the host happens to have binfmt_misc set up. CI must not depend on that, so every
// command names the emulator itself. In a native build the emulator list is empty and the
// command is just the quoted binary.
//
// A test gets the binary's path and this header through flyvo_test_runs_binary() in
// cmake/FlyvoCompiler.cmake.

#include <string>
#include <string_view>

#include "flyvo_test_emulator.h"  // generated: kTestEmulator, a nullptr-terminated argv prefix

namespace flyvo::testsupport {

// One word for /bin/sh, in single quotes (a quote inside becomes '\'').
inline std::string shellQuote(std::string_view word) {
  std::string q = "'";
  for (const char c : word) {
    if (c == '\'') {
      q += "'\\''";
    } else {
      q += c;
    }
  }
  q += '\'';
  return q;
}

// "'qemu-aarch64' '-L' '<sysroot>' '<exe>'" in a cross build, "'<exe>'" in a native one; the
// caller appends the arguments and any redirections.
inline std::string binaryCommand(std::string_view exe) {
  std::string cmd;
  for (const char* const* arg = kTestEmulator; *arg != nullptr; ++arg) {
    cmd += shellQuote(*arg);
    cmd += ' ';
  }
  cmd += shellQuote(exe);
  return cmd;
}

// True when the binaries run under an emulator (a test may pick a smaller workload then; it
// must say why and keep its assertions).
inline constexpr bool runsUnderEmulation() { return kTestEmulator[0] != nullptr; }

}  // namespace flyvo::testsupport
