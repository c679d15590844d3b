#pragma once
// Lock-free single-producer/single-consumer rings of small POD messages: the only way flyvo
// threads hand work to each other on the per-frame path.
//
// Layout follows rigtorp/SPSCQueue: the write index and the read index live on their own cache
// lines, and each side keeps a private copy of the other side's index, so in steady state a
// push or a pop touches only its own line and reloads the other side's index only when the ring
// looks full (producer) or empty (consumer). Loads of the other side's index are acquire and
// stores of one's own index are release: a popped slot is fully written, and a slot is not
// overwritten before the consumer has copied it out.
//
// Interfaces follow ETL: users take an `ISpscRing<T>&` and never carry the capacity in their
// type. `SpscRing<T, N>` holds its slots inline (capacity fixed at compile time);
// `DynamicSpscRing<T>` allocates its slots once, in its constructor, for a capacity read from the
// configuration. Neither allocates after construction.
//
// Messages must be trivially copyable (indices into preallocated slots, timestamps, poses as
// plain floats): a ring copies bytes, never runs destructors, and never owns resources.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>

namespace flyvo {

// Fixed rather than std::hardware_destructive_interference_size: g++ warns that the latter
// changes with -mtune, which would make the layout differ between translation units.
inline constexpr std::size_t kCacheLineBytes = 64;

template <typename T>
concept RingMessage = std::is_trivially_copyable_v<T> && std::is_trivially_destructible_v<T>;

template <RingMessage T>
class ISpscRing {
 public:
  ISpscRing(const ISpscRing&) = delete;
  ISpscRing& operator=(const ISpscRing&) = delete;

  // Producer thread only. False when the ring is full; the message is not stored.
  [[nodiscard]] bool try_push(const T& message) noexcept {
    const std::size_t write = producer_.write.load(std::memory_order_relaxed);
    std::size_t next = write + 1;
    if (next == slot_count_) next = 0;
    if (next == producer_.read_cached) {
      producer_.read_cached = consumer_.read.load(std::memory_order_acquire);
      if (next == producer_.read_cached) return false;
    }
    ::new (static_cast<void*>(slots_ + write)) T(message);
    producer_.write.store(next, std::memory_order_release);
    return true;
  }

  // Consumer thread only. False when the ring is empty; `out` is left untouched.
  [[nodiscard]] bool try_pop(T& out) noexcept {
    const std::size_t read = consumer_.read.load(std::memory_order_relaxed);
    if (read == consumer_.write_cached) {
      consumer_.write_cached = producer_.write.load(std::memory_order_acquire);
      if (read == consumer_.write_cached) return false;
    }
    out = *std::launder(slots_ + read);
    std::size_t next = read + 1;
    if (next == slot_count_) next = 0;
    consumer_.read.store(next, std::memory_order_release);
    return true;
  }

  // Messages the ring can hold at once.
  std::size_t capacity() const noexcept { return slot_count_ - 1; }

  // Exact when called from either end while the other end is idle; otherwise a snapshot that
  // may be stale by the time it is read.
  std::size_t size() const noexcept {
    const std::size_t write = producer_.write.load(std::memory_order_acquire);
    const std::size_t read = consumer_.read.load(std::memory_order_acquire);
    return write >= read ? write - read : write + slot_count_ - read;
  }
  bool empty() const noexcept { return size() == 0; }

 protected:
  // `slots` must have room for `slot_count` messages, one more than the capacity: the spare
  // slot tells full from empty without a shared counter.
  ISpscRing(T* slots, std::size_t slot_count) noexcept : slots_(slots), slot_count_(slot_count) {}
  ~ISpscRing() = default;

 private:
  struct alignas(kCacheLineBytes) ProducerSide {
    std::atomic<std::size_t> write{0};
    std::size_t read_cached = 0;  // producer's last view of consumer_.read
  };
  struct alignas(kCacheLineBytes) ConsumerSide {
    std::atomic<std::size_t> read{0};
    std::size_t write_cached = 0;  // consumer's last view of producer_.write
  };

  // Read-only after construction; on a line of its own so neither side's index shares it.
  alignas(kCacheLineBytes) T* const slots_;
  const std::size_t slot_count_;
  ProducerSide producer_;
  ConsumerSide consumer_;
};

// Capacity fixed at compile time; slots stored inline. Large N makes a large object: construct
// it at start-up in static storage or with make_unique, not on a thread's stack.
template <RingMessage T, std::size_t N>
class SpscRing final : public ISpscRing<T> {
  static_assert(N >= 1, "an SPSC ring needs room for at least one message");

 public:
  SpscRing() noexcept : ISpscRing<T>(reinterpret_cast<T*>(storage_), N + 1) {}

 private:
  // Raw bytes, not T[]: building the ring runs no constructor of T, and T need not be
  // default-constructible. A message's lifetime starts when it is pushed.
  alignas(kCacheLineBytes) alignas(T) std::byte storage_[(N + 1) * sizeof(T)];
};

// Capacity chosen at run time; slots allocated once here and freed in the destructor. The
// constructor does not throw: if the allocation fails the ring has capacity() 0 and refuses
// every push, so check capacity() when it comes from the configuration.
template <RingMessage T>
class DynamicSpscRing final : public ISpscRing<T> {
 public:
  explicit DynamicSpscRing(std::size_t capacity) noexcept
      : DynamicSpscRing(allocate(capacity < 1 ? 1 : capacity), capacity < 1 ? 1 : capacity) {}
  // Bytes a ring of `capacity` messages allocates: one slot more than it holds.
  static constexpr std::size_t bytes(std::size_t capacity) { return ((capacity < 1 ? 1 : capacity) + 1) * sizeof(T); }

 private:
  struct Deleter {
    void operator()(std::byte* p) const noexcept { ::operator delete (p, std::align_val_t{kAlignment}); }
  };
  using Storage = std::unique_ptr<std::byte, Deleter>;
  static constexpr std::size_t kAlignment = alignof(T) > kCacheLineBytes ? alignof(T) : kCacheLineBytes;

  static Storage allocate(std::size_t capacity) noexcept {
    if (capacity > (std::size_t{1} << 40) / sizeof(T)) return Storage();
    return Storage(static_cast<std::byte*>(
        ::operator new ((capacity + 1) * sizeof(T), std::align_val_t{kAlignment}, std::nothrow)));
  }
  // Without storage the ring keeps a single (never touched) slot: always empty and full.
  DynamicSpscRing(Storage storage, std::size_t capacity) noexcept
      : ISpscRing<T>(reinterpret_cast<T*>(storage.get()), storage ? capacity + 1 : 1), storage_(std::move(storage)) {}

  Storage storage_;
};

// "Latest wins" on top of a ring, for streams where only the newest message matters (camera
// frames into the tracker, poses into the output thread). Nothing is ever queued without bound
// and every drop is counted, on the side that drops it:
//  - the consumer's takeLatest() drains everything queued, keeps the newest and hands each older
//    message to a callback (so a frame-slot index goes back to its pool) -> staleDropped();
//  - the producer's publish() refuses when even the drained ring is full, i.e. the consumer is
//    more than capacity() messages behind -> fullDropped(). Give the ring two or more slots so
//    that this only happens when the consumer has stalled.
// Each counter has one writer; either can be read from any thread.
template <RingMessage T>
class LatestWins {
 public:
  explicit LatestWins(ISpscRing<T>& ring) noexcept : ring_(ring) {}

  // Producer thread only. False (and counted) when the ring is full.
  bool publish(const T& message) noexcept {
    if (ring_.try_push(message)) return true;
    producer_.dropped.store(producer_.dropped.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    return false;
  }

  // Consumer thread only. True with the newest queued message in `out`; false if none.
  template <typename OnStale>
  bool takeLatest(T& out, OnStale&& on_stale) noexcept {
    if (!ring_.try_pop(out)) return false;
    T newer = out;
    std::uint64_t stale = 0;
    while (ring_.try_pop(newer)) {
      on_stale(static_cast<const T&>(out));
      out = newer;
      ++stale;
    }
    if (stale != 0) {
      consumer_.dropped.store(consumer_.dropped.load(std::memory_order_relaxed) + stale, std::memory_order_relaxed);
    }
    return true;
  }
  bool takeLatest(T& out) noexcept {
    return takeLatest(out, [](const T&) {});
  }

  std::uint64_t staleDropped() const noexcept { return consumer_.dropped.load(std::memory_order_relaxed); }
  std::uint64_t fullDropped() const noexcept { return producer_.dropped.load(std::memory_order_relaxed); }

 private:
  struct alignas(kCacheLineBytes) Counter {
    std::atomic<std::uint64_t> dropped{0};
  };
  ISpscRing<T>& ring_;  // borrowed for the helper's whole life
  Counter producer_;
  Counter consumer_;
};

}  // namespace flyvo
