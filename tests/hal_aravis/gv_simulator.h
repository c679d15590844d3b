#pragma once
// Aravis's GigE Vision simulator (arv-fake-gv-camera-0.8, package aravis-tools) for tests, in a
// network namespace of the test's own so that no packet — discovery broadcasts included —
// leaves it. Call enterPrivateNetwork() from a namespace-scope initialiser, before main() and
// before any thread exists (unshare(CLONE_NEWNET) moves only the calling thread); every process
// the test spawns afterwards (the simulator, the flyvo binary) shares the namespace.

#include <net/if.h>
#include <sched.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>

namespace flyvo::testsupport {

inline constexpr const char* kGvSimulator = "arv-fake-gv-camera-0.8";
inline constexpr const char* kGvSimulatorAddress = "127.0.0.1";

// True when the process is in a new network namespace with loopback up; otherwise `error`
// says why (no root or CAP_SYS_ADMIN, typically) and the caller skips.
inline bool enterPrivateNetwork(std::string* error) {
  if (unshare(CLONE_NEWNET) != 0) {
    *error = std::string("unshare(CLONE_NEWNET) failed: ") + std::strerror(errno) + " (needs root or CAP_SYS_ADMIN)";
    return false;
  }
  const int s = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, "lo", IFNAMSIZ - 1);
  bool ok = s >= 0 && ioctl(s, SIOCGIFFLAGS, &ifr) == 0;
  ifr.ifr_flags = static_cast<short>(ifr.ifr_flags | IFF_UP);
  ok = ok && ioctl(s, SIOCSIFFLAGS, &ifr) == 0;
  if (!ok) *error = std::string("cannot bring up lo in the new namespace: ") + std::strerror(errno);
  if (s >= 0) close(s);
  return ok;
}

// The simulator on kGvSimulatorAddress, started and stopped by PID.
class GvSimulator {
 public:
  GvSimulator() = default;
  GvSimulator(const GvSimulator&) = delete;
  GvSimulator& operator=(const GvSimulator&) = delete;
  ~GvSimulator() { stop(); }
  // The simulator streams from a real-time thread when the test may use SCHED_FIFO, so a
  // loaded machine does not starve the "camera".
  bool start() {
    char* argv[] = {const_cast<char*>(kGvSimulator), const_cast<char*>("-i"), const_cast<char*>(kGvSimulatorAddress),
                    nullptr};
    // fork + exec rather than posix_spawn, for PR_SET_PDEATHSIG: a test that dies (a sanitizer
    // abort, a crash, ctest's timeout) takes its simulator with it instead of leaving it
    // streaming in an orphaned namespace. The child only makes async-signal-safe calls.
    const pid_t parent = getpid();
    const pid_t pid = fork();
    if (pid < 0) return false;
    if (pid == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (getppid() != parent) _exit(127);  // the parent died before the prctl took effect
      sched_param param{};
      param.sched_priority = kPriority;
      // Refused without CAP_SYS_NICE; the simulator then runs at normal priority.
      (void)sched_setscheduler(0, SCHED_FIFO, &param);
      execvp(kGvSimulator, argv);
      _exit(127);
    }
    pid_ = pid;
    // A child that could not exec exits at once with 127.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // let it bind its GVCP port
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return false;
    }
    sched_param param{};
    realtime_ = sched_getscheduler(pid_) == SCHED_FIFO && sched_getparam(pid_, &param) == 0 &&
                param.sched_priority == kPriority;
    return true;
  }
  void stop(int sig = SIGTERM) {
    if (pid_ <= 0) return;
    kill(pid_, sig);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }
  // True once a UDP socket on the GVCP port (3956) is bound in this namespace, i.e. the
  // simulator can answer discovery; polls /proc/net/udp until `timeout`.
  static bool waitForGvcpPort(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    do {
      std::ifstream udp("/proc/net/udp");
      for (std::string line; std::getline(udp, line);) {
        if (line.find(":0F74 ") != std::string::npos) return true;  // local_address ip:port, hex
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    } while (std::chrono::steady_clock::now() < deadline);
    return false;
  }
  pid_t pid() const { return pid_; }
  bool realtime() const { return realtime_; }

 private:
  static constexpr int kPriority = 20;
  pid_t pid_ = -1;
  bool realtime_ = false;
};

}  // namespace flyvo::testsupport
