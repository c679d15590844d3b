// The libc side of the V4L2 system-call seam.
#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include "flyvo/hal/v4l2/v4l2_camera.h"

namespace flyvo::hal {

namespace {

class LibcSyscalls final : public V4l2Syscalls {
 public:
  int open(const char* path, int flags) override { return ::open(path, flags); }
  int close(int fd) override { return ::close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override { return ::ioctl(fd, request, arg); }
  void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, long offset) override {
    return ::mmap(addr, length, prot, flags, fd, static_cast<off_t>(offset));
  }
  int munmap(void* addr, std::size_t length) override { return ::munmap(addr, length); }
  int poll(pollfd* fds, unsigned long nfds, int timeout_ms) override {
    return ::poll(fds, static_cast<nfds_t>(nfds), timeout_ms);
  }
};

}  // namespace

V4l2Syscalls& libcV4l2Syscalls() {
  static LibcSyscalls syscalls;
  return syscalls;
}

}  // namespace flyvo::hal
