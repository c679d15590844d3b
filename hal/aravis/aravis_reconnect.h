#pragma once
// Reopening a GigE camera blocks for seconds (discovery, GVCP retries, giving up control of the
// dead one), so the attempts run on a worker thread while dequeue() keeps honouring its
// timeout. While the worker runs it owns the camera (device, stream and state); the caller's
// thread only looks at the flags here, and takes everything back at join().

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <thread>

namespace flyvo::hal {

class ReconnectWorker {
 public:
  // One blocking attempt to bring the camera back; on failure it says why.
  using Attempt = std::function<bool(std::string* why)>;

  ReconnectWorker() = default;
  ~ReconnectWorker() { cancel(); }
  ReconnectWorker(const ReconnectWorker&) = delete;
  ReconnectWorker& operator=(const ReconnectWorker&) = delete;

  // Runs `attempt` on an exponential back-off (initial_ns doubling up to max_ns, the first
  // after initial_ns) until one succeeds or cancel() is called.
  void start(Attempt attempt, std::int64_t initial_ns, std::int64_t max_ns);
  // Started and not joined yet: the worker owns the camera.
  bool active() const { return thread_.joinable(); }
  bool running() const { return running_.load(std::memory_order_acquire); }
  // Waits until the worker has finished or deadline_ns (flyvo::nowNs()) has passed.
  void waitUntil(std::int64_t deadline_ns) const;
  // Joins a finished worker; true if an attempt brought the camera back.
  bool join();
  // Stops the attempts after the current one and joins; true if one succeeded meanwhile.
  bool cancel();

  // Attempts made, by the worker and counted by countAttempt().
  std::uint64_t attempts() const { return attempts_.load(); }
  void countAttempt() { attempts_.fetch_add(1); }
  // Why the last attempt failed; valid after join().
  const std::string& lastFailure() const { return why_; }

 private:
  void loop(std::int64_t initial_ns, std::int64_t max_ns);

  Attempt attempt_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> cancel_{false};
  std::atomic<bool> ok_{false};
  std::atomic<std::uint64_t> attempts_{0};
  std::string why_;  // written by the worker, read after join()
};

}  // namespace flyvo::hal
