#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>

#include "alloc_counter.h"
#include "flyvo/core/seqlock.h"

namespace flyvo {
namespace {

// Several words, so that a torn read would show as fields that disagree.
struct Wide {
  std::uint64_t a = 0;
  double b = 0.0;
  std::int32_t c = 0;
  std::uint64_t d = 0;
};

TEST(SeqLock, LoadReturnsTheLastStore) {
  SeqLock<Wide> lock;
  EXPECT_EQ(lock.stores(), 1u);
  EXPECT_EQ(lock.load().a, 0u);
  lock.store({7, 7.5, -7, 70});
  const Wide w = lock.load();
  EXPECT_EQ(w.a, 7u);
  EXPECT_EQ(w.b, 7.5);
  EXPECT_EQ(w.c, -7);
  EXPECT_EQ(w.d, 70u);
  EXPECT_EQ(lock.stores(), 2u);
}

TEST(SeqLock, StoreAndLoadDoNotAllocate) {
  SeqLock<Wide> lock;
  testsupport::AllocWatch watch;
  std::uint64_t sum = 0;
  for (std::uint64_t i = 0; i < 10000; ++i) {
    lock.store({i, 0.0, 0, i});
    sum += lock.load().a;
  }
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_EQ(sum, 10000ull * 9999ull / 2);
}

TEST(SeqLock, ReadersNeverSeeATornValue) {
  SeqLock<Wide> lock;
  constexpr std::uint64_t kStores = 200000;
  std::atomic<bool> done{false};
  std::atomic<int> torn{0};
  std::atomic<int> backwards{0};
  auto reader = [&] {
    std::uint64_t last = 0;
    while (!done.load(std::memory_order_acquire)) {
      const Wide w = lock.load();
      if (w.d != w.a || w.b != static_cast<double>(w.a) || w.c != static_cast<std::int32_t>(w.a & 0xffff)) ++torn;
      if (w.a < last) ++backwards;
      last = w.a;
    }
  };
  std::thread r1(reader);
  std::thread r2(reader);
  for (std::uint64_t i = 1; i <= kStores; ++i) {
    lock.store({i, static_cast<double>(i), static_cast<std::int32_t>(i & 0xffff), i});
  }
  done.store(true, std::memory_order_release);
  r1.join();
  r2.join();
  EXPECT_EQ(torn.load(), 0);
  EXPECT_EQ(backwards.load(), 0);
  EXPECT_EQ(lock.load().a, kStores);
}

}  // namespace
}  // namespace flyvo
