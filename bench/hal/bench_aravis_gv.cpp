// 70 Hz delivery through the Aravis backend from Aravis's GigE Vision simulator
// (arv-fake-gv-camera-0.8) over UDP on loopback: the no-drop measurement that used to be a
// timed pass/fail test. The process moves into a network namespace of its own before main()
// (and before Aravis starts a thread), so no packet leaves it.
//
// Counters: frames received, dropped (sequence gaps), incomplete buffers, Aravis's failures
// and underruns, delivered rate (camera stamps), inter-frame arrival p50/p99/max and dequeue
// latency (arrival minus camera stamp) p50/p99/max. Run it on an idle machine: the simulator,
// Aravis's stream thread and the consumer share the CPUs with whatever else runs.
#include <benchmark/benchmark.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>

#include <string>

#include "flyvo/core/clock.h"
#include "flyvo/core/perf.h"
#include "gv_simulator.h"
#include "gv_stream.h"

namespace flyvo::hal {
namespace {

std::string g_namespace_error;
const bool g_in_namespace = testsupport::enterPrivateNetwork(&g_namespace_error);

// The consumer stands for the pipeline's camera thread, which is real time onboard.
class ConsumerRealtime {
 public:
  ConsumerRealtime() {
    sched_param rt{};
    rt.sched_priority = 10;
    granted_ = pthread_setschedparam(pthread_self(), SCHED_FIFO, &rt) == 0;
  }
  ~ConsumerRealtime() {
    sched_param normal{};
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);
  }
  ConsumerRealtime(const ConsumerRealtime&) = delete;
  ConsumerRealtime& operator=(const ConsumerRealtime&) = delete;
  bool granted() const { return granted_; }

 private:
  bool granted_ = false;
};

double ms(std::int64_t ns) { return static_cast<double>(ns) * 1e-6; }

// Starts the simulator and streams from it into `cam`; false (the benchmark skipped, with the
// reason) when that cannot be done here.
bool startStreaming(benchmark::State& state, testsupport::GvSimulator* sim, AravisCamera* cam) {
  if (!g_in_namespace) {
    state.SkipWithError(("no private network namespace: " + g_namespace_error).c_str());
    return false;
  }
  if (!sim->start()) {
    state.SkipWithError("cannot start arv-fake-gv-camera-0.8 (package aravis-tools)");
    return false;
  }
  StreamConfig s = testsupport::gvVga70();
  const ConfigResult r = testsupport::gvConfigureWithRetry(*cam, s);
  if (r.status == ConfigStatus::kInvalid || !cam->start().isOk()) {
    state.SkipWithError(("the simulator did not stream: " + r.message + " " + cam->lastError().toString()).c_str());
    return false;
  }
  return true;
}

void BM_AravisGv70Hz(benchmark::State& state) {
  const auto frames = static_cast<int>(state.range(0));
  testsupport::GvSimulator sim;
  AravisCamera cam(testsupport::gvByIp());
  if (!startStreaming(state, &sim, &cam)) return;
  ConsumerRealtime consumer;
  PerfCounter inter_frame, latency;
  std::uint64_t dropped = 0;
  std::int64_t first_t_ns = 0, last_t_ns = 0, last_received_ns = 0;
  int received = 0;
  for (auto _ : state) {
    for (int i = 0; i < frames; ++i) {
      FrameView f;
      if (cam.dequeue(1'000'000'000, &f) != DequeueResult::kFrame) {
        state.SkipWithError(("no frame within 1 s: " + cam.lastError().toString()).c_str());
        return;
      }
      if (received > 0) {
        dropped += f.meta.dropped_before;
        inter_frame.record(f.meta.t_received_ns - last_received_ns);
      } else {
        first_t_ns = f.meta.t_ns;
      }
      last_t_ns = f.meta.t_ns;
      last_received_ns = f.meta.t_received_ns;
      latency.record(f.meta.t_received_ns - f.meta.t_ns);
      ++received;
      cam.requeue(f);
    }
  }
  const AravisStats& st = cam.stats();
  const PerfStats gap = inter_frame.stats();
  const PerfStats lat = latency.stats();
  state.counters["frames"] = received;
  state.counters["dropped"] = static_cast<double>(dropped);
  state.counters["incomplete"] = static_cast<double>(st.incomplete);
  state.counters["aravis_failures"] = static_cast<double>(st.stream_failures);
  state.counters["underruns"] = static_cast<double>(st.stream_underruns);
  state.counters["delivered_hz"] = (received - 1) / (static_cast<double>(last_t_ns - first_t_ns) * 1e-9);
  state.counters["gap_p50_ms"] = ms(gap.p50_ns);
  state.counters["gap_p99_ms"] = ms(gap.p99_ns);
  state.counters["gap_max_ms"] = ms(gap.max_ns);
  state.counters["latency_p50_ms"] = ms(lat.p50_ns);
  state.counters["latency_p99_ms"] = ms(lat.p99_ns);
  state.counters["latency_max_ms"] = ms(lat.max_ns);
  state.SetLabel(std::string("752x480 Mono8 requested 70 Hz; SCHED_FIFO simulator ") + (sim.realtime() ? "yes" : "no") +
                 ", stream thread " + (cam.streamThreadRealtime() ? "yes" : "no") + ", consumer " +
                 (consumer.granted() ? "yes" : "no"));
}
BENCHMARK(BM_AravisGv70Hz)->Arg(700)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// How long dequeue(200 ms) takes while the camera is gone (the simulator killed): the backend
// reopens on its worker thread, so each call should come back near its timeout. Also reports
// how long the kill took to show as kDisconnected.
void BM_AravisGvDequeueWhileDisconnected(benchmark::State& state) {
  testsupport::GvSimulator sim;
  AravisCamera cam(testsupport::gvByIp());
  if (!startStreaming(state, &sim, &cam)) return;
  FrameView f;
  for (int i = 0; i < 20; ++i) {
    if (cam.dequeue(1'000'000'000, &f) != DequeueResult::kFrame) {
      state.SkipWithError(("no frame within 1 s: " + cam.lastError().toString()).c_str());
      return;
    }
    cam.requeue(f);
  }
  sim.stop(SIGKILL);
  const std::int64_t killed_ns = nowNs();
  DequeueResult d = DequeueResult::kFrame;
  for (int calls = 0; calls < 100 && d != DequeueResult::kDisconnected; ++calls) {
    d = cam.dequeue(200'000'000, &f);
    if (d == DequeueResult::kFrame) cam.requeue(f);  // frames already in flight
  }
  if (d != DequeueResult::kDisconnected) {
    state.SkipWithError("the kill was never reported as a disconnect");
    return;
  }
  const std::int64_t detect_ns = nowNs() - killed_ns;
  PerfCounter call;
  for (auto _ : state) {
    const std::int64_t t0 = nowNs();
    d = cam.dequeue(200'000'000, &f);
    const std::int64_t took_ns = nowNs() - t0;
    call.record(took_ns);
    state.SetIterationTime(static_cast<double>(took_ns) * 1e-9);
    if (d != DequeueResult::kDisconnected) {
      state.SkipWithError("a dequeue without the camera did not report kDisconnected");
      return;
    }
  }
  const PerfStats st = call.stats();
  state.counters["detect_s"] = static_cast<double>(detect_ns) * 1e-9;
  state.counters["call_p50_ms"] = ms(st.p50_ns);
  state.counters["call_max_ms"] = ms(st.max_ns);
  state.SetLabel("dequeue(200 ms) while the simulator is dead");
}
BENCHMARK(BM_AravisGvDequeueWhileDisconnected)->Iterations(10)->Unit(benchmark::kMillisecond)->UseManualTime();

}  // namespace
}  // namespace flyvo::hal

BENCHMARK_MAIN();
