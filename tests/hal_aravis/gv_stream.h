#pragma once
// The stream the GigE Vision simulator tests and bench_aravis_gv ask for: the onboard camera's
// 752x480 Mono8 at 70 Hz, opened by IP with a real-time stream thread.

#include "flyvo/core/clock.h"
#include "flyvo/hal/aravis/aravis_camera.h"
#include "gv_simulator.h"

namespace flyvo::testsupport {

inline hal::AravisOptions gvByIp() {
  hal::AravisOptions o;
  o.device = kGvSimulatorAddress;
  o.stream_thread_priority = 20;  // as onboard: the camera thread is real time
  return o;
}

inline hal::StreamConfig gvVga70() {
  hal::StreamConfig s;
  s.width = 752;
  s.height = 480;
  s.format = hal::PixelFormat::kGray8;
  s.fps = 70.0;
  s.buffer_count = 16;
  // The simulator's ramp scales with exposure: a short one gives black frames.
  s.exposure_us = 8000.0;
  return s;
}

// The simulator takes a moment to answer discovery after a (re)start.
inline hal::ConfigResult gvConfigureWithRetry(hal::AravisCamera& cam, hal::StreamConfig& s) {
  hal::ConfigResult r;
  for (int i = 0; i < 10; ++i) {
    hal::StreamConfig attempt = s;
    r = cam.configure(attempt);
    if (r.status != hal::ConfigStatus::kInvalid) {
      s = attempt;
      return r;
    }
    sleepForNs(300'000'000);
  }
  return r;
}

}  // namespace flyvo::testsupport
