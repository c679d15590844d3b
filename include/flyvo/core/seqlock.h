#pragma once
// The latest value of a small trivially copyable struct, written by one thread and read by any
// number of others without locks: a sequence lock. A reader never blocks the writer and never
// sees a half-written value; it retries while a write is in progress, which for a value of a
// few cache lines is a handful of loads. Use it where only the newest value matters (a pose
// correction, a status) and several threads read it; an SPSC ring (spsc_ring.h) where every
// message must arrive, and its LatestWins where one consumer drains a queue to the newest.
//
// The value is held as relaxed atomic words, ordered by fences around the sequence counter
// (Boehm, "Can seqlocks get along with programming language memory models?", 2012), so that
// the torn reads a retry discards are not data races. Neither side allocates.

#include <array>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "flyvo/core/spsc_ring.h"

namespace flyvo {

template <typename T>
requires std::is_trivially_copyable_v<T>
class SeqLock {
 public:
  SeqLock() { store(T{}); }
  explicit SeqLock(const T& value) { store(value); }
  SeqLock(const SeqLock&) = delete;
  SeqLock& operator=(const SeqLock&) = delete;

  // The one writer.
  void store(const T& value) {
    std::array<std::uint64_t, kWords> buf{};
    std::memcpy(buf.data(), &value, sizeof(T));
    const std::uint64_t seq = seq_.load(std::memory_order_relaxed);
    seq_.store(seq + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(buf[i], std::memory_order_relaxed);
    seq_.store(seq + 2, std::memory_order_release);
  }

  // Any thread.
  T load() const {
    std::array<std::uint64_t, kWords> buf{};
    for (;;) {
      const std::uint64_t before = seq_.load(std::memory_order_acquire);
      if (before & 1u) continue;
      for (std::size_t i = 0; i < kWords; ++i) buf[i] = words_[i].load(std::memory_order_relaxed);
      std::atomic_thread_fence(std::memory_order_acquire);
      if (seq_.load(std::memory_order_relaxed) == before) break;
    }
    T value;
    std::memcpy(static_cast<void*>(&value), buf.data(), sizeof(T));
    return value;
  }

  // How many values have been stored (the constructor's counts as one): a reader that keeps
  // the last count it saw can tell a new value from the one it already has.
  std::uint64_t stores() const { return seq_.load(std::memory_order_acquire) / 2; }

 private:
  static constexpr std::size_t kWords = (sizeof(T) + sizeof(std::uint64_t) - 1) / sizeof(std::uint64_t);

  alignas(kCacheLineBytes) std::atomic<std::uint64_t> seq_{0};
  std::array<std::atomic<std::uint64_t>, kWords> words_{};
};

}  // namespace flyvo
