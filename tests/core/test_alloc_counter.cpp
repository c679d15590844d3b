#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <new>
#include <thread>
#include <vector>

#include "alloc_counter.h"

namespace flyvo {
namespace {

using testsupport::AllocWatch;

// Keeps the optimiser from eliding a new/delete pair (allowed since C++14).
template <typename T>
void escape(T* p) {
  asm volatile("" : : "g"(p) : "memory");
}

TEST(AllocCounter, CountsEveryVectorGrowth) {
  std::vector<int> v;
  std::size_t capacity_changes = 0;
  AllocWatch watch;
  for (int i = 0; i < 1000; ++i) {
    const std::size_t before = v.capacity();
    v.push_back(i);
    if (v.capacity() != before) ++capacity_changes;
  }
  EXPECT_GT(capacity_changes, 1u);
  EXPECT_EQ(watch.allocations(), capacity_changes);
  EXPECT_EQ(watch.deallocations(), capacity_changes - 1) << "each growth frees the old block";
  EXPECT_GE(watch.bytes(), 1000 * sizeof(int));
}

TEST(AllocCounter, ZeroForALoopThatDoesNotAllocate) {
  std::vector<int> v;
  v.reserve(1000);
  AllocWatch watch;
  long sum = 0;
  for (int i = 0; i < 1000; ++i) {
    v.push_back(i);
    sum += v.back();
  }
  v.clear();
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_EQ(watch.deallocations(), 0u);
  EXPECT_EQ(sum, 999 * 1000 / 2);
}

struct alignas(128) OverAligned {
  char bytes[256];
};

TEST(AllocCounter, CountsArrayNothrowAndAlignedForms) {
  AllocWatch watch;
  auto* a = new int[10];
  escape(a);
  delete[] a;
  auto* b = new (std::nothrow) int(3);
  escape(b);
  delete b;
  auto* c = new OverAligned;  // aligned operator new
  escape(c);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(c) % 128, 0u);
  delete c;
  auto* d = new OverAligned[3];
  escape(d);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(d) % 128, 0u);
  delete[] d;
  void* e = ::operator new[](100, std::align_val_t{64}, std::nothrow);
  escape(e);
  ::operator delete[](e, std::align_val_t{64}, std::nothrow);
  EXPECT_EQ(watch.allocations(), 5u);
  EXPECT_EQ(watch.deallocations(), 5u);
}

TEST(AllocCounter, ReadsAnotherRegisteredThreadsCounts) {
  EXPECT_FALSE(testsupport::registeredThreadAllocs("alloc-test-worker-never").has_value());
  std::thread worker([] {
    ASSERT_TRUE(testsupport::registerThisThread("alloc-test-worker"));
    std::vector<std::unique_ptr<int>> keep;
    keep.reserve(5);  // one allocation
    for (int i = 0; i < 5; ++i) keep.push_back(std::make_unique<int>(i));
    escape(keep.data());
    // keep is freed here: 6 deallocations
  });
  worker.join();
  const auto counts = testsupport::registeredThreadAllocs("alloc-test-worker");
  ASSERT_TRUE(counts.has_value());
  EXPECT_EQ(counts->allocations, 6u);
  EXPECT_GE(counts->deallocations, 6u);  // the thread's own start-up state may be freed too

  // The main thread's count is its own: a quiet main thread stays at zero.
  AllocWatch main_watch;
  std::thread quiet([] {
    ASSERT_TRUE(testsupport::registerThisThread("alloc-test-quiet"));
    volatile int x = 0;
    for (int i = 0; i < 1000; ++i) x = x + i;
  });
  quiet.join();
  const auto quiet_counts = testsupport::registeredThreadAllocs("alloc-test-quiet");
  ASSERT_TRUE(quiet_counts.has_value());
  EXPECT_EQ(quiet_counts->allocations, 0u);
}

TEST(AllocCounter, RejectsBadNames) {
  EXPECT_FALSE(testsupport::registerThisThread(nullptr));
  EXPECT_FALSE(testsupport::registerThisThread(""));
  EXPECT_FALSE(testsupport::registerThisThread("a-name-that-is-far-too-long-for-a-slot"));
}

TEST(AllocCounter, ProcessTotalsIncludeOtherThreads) {
  const auto before = testsupport::processAllocs();
  std::thread t([] {
    auto p = std::make_unique<long>(1);
    escape(p.get());
  });
  t.join();
  const auto after = testsupport::processAllocs();
  EXPECT_GE(after.allocations - before.allocations, 2u);  // thread state + the long
}

}  // namespace
}  // namespace flyvo
