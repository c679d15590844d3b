#pragma once
// Aravis's GigE Vision simulator (arv-fake-gv-camera-0.8) for tests, inside a network namespace
// of the test process's own so that no packet (discovery broadcasts included) leaves it.
// Child processes (the simulator, flyvo-capture) inherit the namespace.
#include <net/if.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "flyvo/hal/common/clock.h"

extern char** environ;

namespace flyvo::hal::testsupport {

inline constexpr const char* kSimulator = "arv-fake-gv-camera-0.8";
inline constexpr const char* kSimulatorAddress = "127.0.0.1";

// Moves the calling process into a new network namespace with loopback up. Call it before
// anything starts a thread (a namespace-scope initialiser does). Returns "" on success, else
// why it failed (it needs root or CAP_SYS_ADMIN).
inline std::string enterPrivateNetwork() {
  if (unshare(CLONE_NEWNET) != 0) {
    return std::string("unshare(CLONE_NEWNET) failed: ") + std::strerror(errno) + " (needs root or CAP_SYS_ADMIN)";
  }
  const int s = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, "lo", IFNAMSIZ - 1);
  bool ok = s >= 0 && ioctl(s, SIOCGIFFLAGS, &ifr) == 0;
  ifr.ifr_flags = static_cast<short>(ifr.ifr_flags | IFF_UP);
  ok = ok && ioctl(s, SIOCSIFFLAGS, &ifr) == 0;
  std::string error;
  if (!ok) error = std::string("cannot bring up lo in the new namespace: ") + std::strerror(errno);
  if (s >= 0) close(s);
  return error;
}

// The simulator process, started and stopped by PID.
class Simulator {
 public:
  Simulator() = default;
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;
  ~Simulator() { stop(); }
  // The simulator streams from a real-time thread when the test may use SCHED_FIFO, so a
  // loaded machine does not starve the "camera".
  bool start() {
    char* argv[] = {const_cast<char*>(kSimulator), const_cast<char*>("-i"), const_cast<char*>(kSimulatorAddress),
                    nullptr};
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    sched_param param{};
    param.sched_priority = kSimulatorPriority;
    posix_spawnattr_setschedpolicy(&attr, SCHED_FIFO);
    posix_spawnattr_setschedparam(&attr, &param);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSCHEDULER);
    realtime_ = posix_spawnp(&pid_, kSimulator, nullptr, &attr, argv, environ) == 0;
    posix_spawnattr_destroy(&attr);
    if (!realtime_ && posix_spawnp(&pid_, kSimulator, nullptr, nullptr, argv, environ) != 0) {
      pid_ = -1;
      return false;
    }
    sleepForNs(300'000'000);  // let it bind its GVCP port
    return true;
  }
  void stop(int sig = SIGTERM) {
    if (pid_ <= 0) return;
    kill(pid_, sig);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }
  pid_t pid() const { return pid_; }
  bool realtime() const { return realtime_; }

 private:
  static constexpr int kSimulatorPriority = 20;
  pid_t pid_ = -1;
  bool realtime_ = false;
};

}  // namespace flyvo::hal::testsupport
