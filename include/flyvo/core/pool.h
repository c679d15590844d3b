#pragma once
// A fixed-capacity pool of reusable slots, sized once at start-up. Frames, keyframes, seeds and
// map points live in pools like this; threads pass `SlotId`s (an index plus a generation, both
// plain integers) through SPSC rings, never pointers or shared_ptr.
//
// All slots are default-constructed in the constructor, the only call that allocates. After
// that, acquire() hands out a free slot as it was left (the caller resets what it needs) and
// release() returns it. When every slot is in use, the pool follows an explicit policy:
//  - kRefuse: acquire() fails and the refusal is counted;
//  - kEvictOldest: the slot acquired longest ago is reclaimed for the new owner and the
//    eviction is counted. The evicted SlotId goes stale (its generation no longer matches), so
//    a late release() or get() with it is detected instead of corrupting the new owner's data.
//
// Threading: one thread owns the pool and is the only one that calls acquire() and release().
// Other threads may read a slot they were handed through a ring, and hand its SlotId back
// through another ring for the owner to release. kEvictOldest reclaims slots without asking
// their readers, so use it only for slots that no other thread is still reading; use kRefuse
// for slots that cross threads.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

namespace flyvo {

enum class PoolFullPolicy { kRefuse, kEvictOldest };

struct SlotId {
  std::uint32_t index = std::numeric_limits<std::uint32_t>::max();
  std::uint32_t generation = 0;

  bool valid() const { return index != std::numeric_limits<std::uint32_t>::max(); }
  friend bool operator==(const SlotId&, const SlotId&) = default;
};

template <typename T>
class SlotPool {
 public:
  // `capacity` must be at least 1 and below 2^32 - 1; it is clamped into that range.
  SlotPool(std::size_t capacity, PoolFullPolicy policy)
      : policy_(policy),
        slots_(clampCapacity(capacity)),
        generation_(slots_.size(), 0),
        in_use_(slots_.size(), 0),
        older_(slots_.size(), kNone),
        newer_(slots_.size(), kNone),
        free_(slots_.size()) {
    // Hand out low indices first: easier to read in logs and tests.
    for (std::size_t i = 0; i < free_.size(); ++i) {
      free_[i] = static_cast<std::uint32_t>(free_.size() - 1 - i);
    }
    free_count_ = free_.size();
  }

  SlotPool(const SlotPool&) = delete;
  SlotPool& operator=(const SlotPool&) = delete;

  // A free slot, or the oldest live one under kEvictOldest (then *evicted, if given, names the
  // id that went stale). std::nullopt when full under kRefuse.
  [[nodiscard]] std::optional<SlotId> acquire(SlotId* evicted = nullptr) noexcept {
    std::uint32_t index;
    if (free_count_ > 0) {
      index = free_[--free_count_];
    } else if (policy_ == PoolFullPolicy::kEvictOldest) {
      index = oldest_;
      if (evicted != nullptr) *evicted = SlotId{index, generation_[index]};
      unlink(index);
      ++generation_[index];
      ++evicted_count_;
    } else {
      ++refused_count_;
      return std::nullopt;
    }
    in_use_[index] = 1;
    linkNewest(index);
    return SlotId{index, generation_[index]};
  }

  // False (and nothing changes) when `id` is stale, out of range or already released.
  bool release(SlotId id) noexcept {
    if (!isLive(id)) return false;
    unlink(id.index);
    in_use_[id.index] = 0;
    ++generation_[id.index];
    free_[free_count_++] = id.index;
    return true;
  }

  // The slot's object, or nullptr when `id` is not live.
  T* get(SlotId id) noexcept { return isLive(id) ? &slots_[id.index] : nullptr; }
  const T* get(SlotId id) const noexcept { return isLive(id) ? &slots_[id.index] : nullptr; }

  bool isLive(SlotId id) const noexcept {
    return id.index < slots_.size() && in_use_[id.index] != 0 &&
           generation_[id.index] == id.generation;
  }

  std::size_t capacity() const noexcept { return slots_.size(); }
  std::size_t inUse() const noexcept { return slots_.size() - free_count_; }
  PoolFullPolicy policy() const noexcept { return policy_; }
  std::uint64_t refusedCount() const noexcept { return refused_count_; }
  std::uint64_t evictedCount() const noexcept { return evicted_count_; }

 private:
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

  static std::size_t clampCapacity(std::size_t capacity) {
    if (capacity < 1) return 1;
    if (capacity >= kNone) return kNone - 1;
    return capacity;
  }

  // Live slots form a doubly linked list in acquisition order, kept in index arrays so that
  // finding and unlinking the oldest is O(1) and allocation-free.
  void linkNewest(std::uint32_t index) noexcept {
    older_[index] = newest_;
    newer_[index] = kNone;
    if (newest_ != kNone) newer_[newest_] = index;
    newest_ = index;
    if (oldest_ == kNone) oldest_ = index;
  }
  void unlink(std::uint32_t index) noexcept {
    const std::uint32_t older = older_[index];
    const std::uint32_t newer = newer_[index];
    if (older != kNone) newer_[older] = newer; else oldest_ = newer;
    if (newer != kNone) older_[newer] = older; else newest_ = older;
    older_[index] = kNone;
    newer_[index] = kNone;
  }

  PoolFullPolicy policy_;
  std::vector<T> slots_;
  std::vector<std::uint32_t> generation_;
  std::vector<std::uint8_t> in_use_;
  std::vector<std::uint32_t> older_;
  std::vector<std::uint32_t> newer_;
  std::vector<std::uint32_t> free_;  // stack of free indices
  std::size_t free_count_ = 0;
  std::uint32_t oldest_ = kNone;
  std::uint32_t newest_ = kNone;
  std::uint64_t refused_count_ = 0;
  std::uint64_t evicted_count_ = 0;
};

}  // namespace flyvo
