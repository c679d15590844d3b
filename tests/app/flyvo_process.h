#pragma once
// The `flyvo` binary as a child process for end-to-end tests: stdout and stderr go to files, it
// is stopped by signal and waited for with a deadline, and killed by its PID if the test ends
// early. The binary's path comes from CMake (FLYVO_BINARY); under a cross build it runs through
// the emulator (kTestEmulator, from flyvo::test_binary_command).

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "flyvo_test_emulator.h"
#include "temp_dir.h"

extern char** environ;

namespace flyvo::testsupport {

using Clock = std::chrono::steady_clock;

#ifndef FLYVO_BINARY
#error "FLYVO_BINARY must name the flyvo executable"
#endif

// flyvo as a child process, stdout and stderr in files; killed by its pid if the test ends early.
class FlyvoProcess {
 public:
  ~FlyvoProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  bool start(const std::vector<std::string>& args, const std::filesystem::path& out, const std::filesystem::path& err) {
    std::vector<std::string> cmd;
    for (const char* const* w = kTestEmulator; *w != nullptr; ++w) cmd.emplace_back(*w);
    cmd.push_back(FLYVO_BINARY);
    cmd.insert(cmd.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& s : cmd) argv.push_back(s.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int rc = ::posix_spawnp(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) pid_ = -1;
    return rc == 0;
  }
  bool running() {
    if (pid_ <= 0) return false;
    int status = 0;
    struct rusage usage {};
    if (::wait4(pid_, &status, WNOHANG, &usage) == pid_) {
      pid_ = -1;
      status_ = status;
      peak_rss_kib_ = usage.ru_maxrss;
      return false;
    }
    return true;
  }
  pid_t pid() const { return pid_; }
  // Peak resident memory of the ended child (KiB, the kernel's ru_maxrss); -1 before it ended.
  long peakRssKib() const { return peak_rss_kib_; }
  void signal(int sig) {
    if (pid_ > 0) ::kill(pid_, sig);
  }
  // Raw wait status, or -1 when still running at the deadline.
  int wait(Clock::time_point deadline) {
    while (running()) {
      if (Clock::now() > deadline) return -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return status_;
  }

 private:
  pid_t pid_ = -1;
  int status_ = -1;
  long peak_rss_kib_ = -1;
};

// A temporary folder per test (kept when the test fails) for the config, the run's stdout and
// stderr and its outputs.
class FlyvoTest : public TempDirTest {
 protected:
  std::string writeConfig(const std::string& text) { return write("flyvo.yaml", text); }
  std::string out() const { return readFile(dir_ / "stdout.txt"); }
  std::string err() const { return readFile(dir_ / "stderr.txt"); }
  bool start(FlyvoProcess& p, const std::string& config) {
    return p.start({"--config", config}, dir_ / "stdout.txt", dir_ / "stderr.txt");
  }
  // Pose lines (not comments) in the trajectory log so far.
  static int poseLines(const std::filesystem::path& p) {
    std::ifstream in(p);
    int n = 0;
    for (std::string line; std::getline(in, line);) {
      if (!line.empty() && line[0] != '#') ++n;
    }
    return n;
  }
  // The number after `label` in the run's stdout, or -1.
  long long reported(const std::string& label) const {
    const std::string o = out();
    const auto pos = o.find(label);
    if (pos == std::string::npos) return -1;
    return std::atoll(o.c_str() + pos + label.size());
  }
};

}  // namespace flyvo::testsupport
