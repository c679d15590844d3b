#pragma once
// Benchmarks pin their measuring thread to one core so that runs compare (no migrations). The
// last core the process may use, because the first takes most of the interrupts.

#include <pthread.h>
#include <sched.h>

namespace flyvo::testsupport {

// Pins the calling thread; false (and unpinned) when the affinity cannot be read or set.
inline bool pinToOneCpu() {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (pthread_getaffinity_np(pthread_self(), sizeof allowed, &allowed) != 0) return false;
  int last = -1;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &allowed)) last = c;
  }
  if (last < 0) return false;
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(last, &one);
  return pthread_setaffinity_np(pthread_self(), sizeof one, &one) == 0;
}

}  // namespace flyvo::testsupport
