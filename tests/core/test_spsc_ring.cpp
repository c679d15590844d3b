#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/core/spsc_ring.h"
#include "hang_guard.h"

namespace flyvo {
namespace {

// Trivially copyable, so a ring accepts it, but its default constructor is observable.
struct Counted {
  static inline int default_constructed = 0;
  Counted() { ++default_constructed; }
  explicit Counted(int v) : value(v) {}
  Counted(const Counted&) = default;
  Counted& operator=(const Counted&) = default;
  int value = 0;
};
static_assert(RingMessage<Counted>);

struct NonTrivialDtor {
  ~NonTrivialDtor() {}
  int v = 0;
};

template <typename T>
concept CanMakeRing = requires {
  typename SpscRing<T, 4>;
};

static_assert(CanMakeRing<int>);
static_assert(!CanMakeRing<std::string>, "a ring must refuse messages that own resources");
static_assert(!CanMakeRing<NonTrivialDtor>);
static_assert(!RingMessage<std::vector<int>>);

// Each index on its own line: the three-line minimum is the slots pointer, producer, consumer.
static_assert(alignof(ISpscRing<int>) >= kCacheLineBytes);
static_assert(sizeof(ISpscRing<int>) >= 3 * kCacheLineBytes);

// Written against the size-erased interface, as pipeline code is.
void expectFifoBehaviour(ISpscRing<int>& ring) {
  int out = -1;
  EXPECT_TRUE(ring.empty());
  EXPECT_FALSE(ring.try_pop(out));
  EXPECT_EQ(out, -1) << "a failed pop must not touch its output";
  for (int i = 0; i < static_cast<int>(ring.capacity()); ++i) {
    EXPECT_TRUE(ring.try_push(i)) << "push " << i << " of capacity " << ring.capacity();
  }
  EXPECT_EQ(ring.size(), ring.capacity());
  EXPECT_FALSE(ring.try_push(999)) << "push into a full ring must fail";
  for (int i = 0; i < static_cast<int>(ring.capacity()); ++i) {
    ASSERT_TRUE(ring.try_pop(out));
    EXPECT_EQ(out, i);
  }
  EXPECT_FALSE(ring.try_pop(out));
  EXPECT_TRUE(ring.empty());
}

TEST(SpscRing, FullAndEmptyStaticCapacity) {
  auto ring = std::make_unique<SpscRing<int, 4>>();
  EXPECT_EQ(ring->capacity(), 4u);
  expectFifoBehaviour(*ring);
}

TEST(SpscRing, FullAndEmptyDynamicCapacity) {
  DynamicSpscRing<int> ring(7);
  EXPECT_EQ(ring.capacity(), 7u);
  expectFifoBehaviour(ring);
  DynamicSpscRing<int> one(1);
  EXPECT_EQ(one.capacity(), 1u);
  expectFifoBehaviour(one);
}

TEST(SpscRing, DynamicRingThatCannotAllocateRefusesEverything) {
  DynamicSpscRing<std::uint64_t> ring(std::size_t{1} << 62);
  EXPECT_EQ(ring.capacity(), 0u);
  EXPECT_FALSE(ring.try_push(1));
  std::uint64_t out = 0;
  EXPECT_FALSE(ring.try_pop(out));
  EXPECT_TRUE(ring.empty());
}

TEST(SpscRing, WrapAroundKeepsOrderAtEveryOffset) {
  SpscRing<int, 3> ring;
  int next_in = 0;
  int next_out = 0;
  // Fill levels 1..3 at every start offset, many times round the slot array.
  for (int round = 0; round < 200; ++round) {
    const int burst = 1 + round % 3;
    for (int k = 0; k < burst; ++k) ASSERT_TRUE(ring.try_push(next_in++));
    EXPECT_EQ(ring.size(), static_cast<std::size_t>(burst));
    if (burst == 3) {
      EXPECT_FALSE(ring.try_push(-1));
    }
    int out = 0;
    for (int k = 0; k < burst; ++k) {
      ASSERT_TRUE(ring.try_pop(out));
      EXPECT_EQ(out, next_out++);
    }
    EXPECT_FALSE(ring.try_pop(out));
  }
  EXPECT_EQ(next_in, next_out);
}

TEST(SpscRing, RunsNoConstructorsOfTheMessage) {
  Counted::default_constructed = 0;
  {
    SpscRing<Counted, 16> ring;
    DynamicSpscRing<Counted> dyn(16);
    EXPECT_EQ(Counted::default_constructed, 0) << "building a ring must not construct slots";
    Counted out(0);
    for (int i = 0; i < 40; ++i) {
      ASSERT_TRUE(ring.try_push(Counted(i)));
      ASSERT_TRUE(dyn.try_push(Counted(-i)));
      ASSERT_TRUE(ring.try_pop(out));
      EXPECT_EQ(out.value, i);
      ASSERT_TRUE(dyn.try_pop(out));
      EXPECT_EQ(out.value, -i);
    }
    // Leave messages in the rings: destroying a ring holding messages is fine for PODs.
    ASSERT_TRUE(ring.try_push(Counted(1)));
  }
  EXPECT_EQ(Counted::default_constructed, 0);
}

TEST(SpscRing, PushAndPopDoNotAllocate) {
  DynamicSpscRing<std::uint64_t> ring(64);  // the one allocation, before the watch starts
  testsupport::AllocWatch watch;
  std::uint64_t out = 0;
  std::uint64_t sum = 0;
  for (std::uint64_t i = 0; i < 10000; ++i) {
    if (!ring.try_push(i)) ADD_FAILURE() << "push " << i;
    if (ring.try_pop(out)) sum += out;
  }
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_EQ(sum, 10000ull * 9999ull / 2);
}

TEST(SpscRing, DynamicRingAllocatesOnlyInItsConstructor) {
  testsupport::AllocWatch watch;
  {
    DynamicSpscRing<std::uint64_t> ring(100);
    EXPECT_EQ(watch.allocations(), 1u);
    EXPECT_GE(watch.bytes(), 101 * sizeof(std::uint64_t));
  }
  EXPECT_EQ(watch.deallocations(), 1u);
}

// A multi-word message: a torn read would break the relation between its fields.
struct Sample {
  std::uint64_t seq;
  std::uint64_t a;
  std::uint64_t b;
};

TEST(SpscRing, TwoThreadStressKeepsOrderAndChecksum) {
  constexpr std::uint64_t kItems = 4'000'000;
  auto ring = std::make_unique<SpscRing<Sample, 1023>>();
  // A guard so a bug shows as a failure, not a hung CI job; it is far above any real run time.
  const auto deadline = std::chrono::steady_clock::now() + testsupport::hangGuard(std::chrono::seconds(120));

  std::uint64_t produced_sum = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems; ++i) {
      const Sample s{i, i * 0x9E3779B97F4A7C15ull, ~(i * 0x9E3779B97F4A7C15ull)};
      while (!ring->try_push(s)) {
        if (std::chrono::steady_clock::now() > deadline) return;
        std::this_thread::yield();
      }
      produced_sum += i;
    }
  });

  std::uint64_t consumed = 0;
  std::uint64_t sum = 0;
  std::uint64_t order_errors = 0;
  std::uint64_t torn = 0;
  Sample s{};
  while (consumed < kItems) {
    if (!ring->try_pop(s)) {
      if (std::chrono::steady_clock::now() > deadline) break;
      std::this_thread::yield();
      continue;
    }
    if (s.seq != consumed) ++order_errors;
    if (s.a != s.seq * 0x9E3779B97F4A7C15ull || s.b != ~s.a) ++torn;
    sum += s.seq;
    ++consumed;
  }
  producer.join();
  ASSERT_EQ(consumed, kItems) << "stress test hit its 120 s guard";
  EXPECT_EQ(order_errors, 0u);
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(sum, kItems * (kItems - 1) / 2);
  EXPECT_EQ(sum, produced_sum);
  EXPECT_TRUE(ring->empty());
}

TEST(LatestWins, ConsumerKeepsNewestAndCountsStale) {
  SpscRing<int, 4> ring;
  LatestWins<int> latest(ring);
  int out = 0;
  EXPECT_FALSE(latest.takeLatest(out));
  EXPECT_TRUE(latest.publish(1));
  EXPECT_TRUE(latest.publish(2));
  EXPECT_TRUE(latest.publish(3));
  std::vector<int> stale;
  stale.reserve(8);
  ASSERT_TRUE(latest.takeLatest(out, [&](const int& v) { stale.push_back(v); }));
  EXPECT_EQ(out, 3);
  EXPECT_EQ(stale, (std::vector<int>{1, 2})) << "stale entries go to the callback, oldest first";
  EXPECT_EQ(latest.staleDropped(), 2u);
  EXPECT_TRUE(ring.empty());

  ASSERT_TRUE(latest.publish(4));
  ASSERT_TRUE(latest.takeLatest(out));
  EXPECT_EQ(out, 4);
  EXPECT_EQ(latest.staleDropped(), 2u) << "a single queued entry is not stale";
}

TEST(LatestWins, ProducerCountsRefusalsWhenConsumerStalls) {
  SpscRing<int, 2> ring;
  LatestWins<int> latest(ring);
  EXPECT_TRUE(latest.publish(1));
  EXPECT_TRUE(latest.publish(2));
  EXPECT_FALSE(latest.publish(3));
  EXPECT_FALSE(latest.publish(4));
  EXPECT_EQ(latest.fullDropped(), 2u);
  int out = 0;
  ASSERT_TRUE(latest.takeLatest(out));
  EXPECT_EQ(out, 2);
  EXPECT_EQ(latest.staleDropped(), 1u);
}

TEST(LatestWins, TwoThreadsAccountForEveryMessage) {
  constexpr std::uint64_t kItems = 1'000'000;
  SpscRing<std::uint64_t, 4> ring;
  LatestWins<std::uint64_t> latest(ring);
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (std::uint64_t i = 1; i <= kItems; ++i) (void)latest.publish(i);
    done.store(true, std::memory_order_release);
  });
  std::uint64_t taken = 0;
  std::uint64_t last = 0;
  std::uint64_t not_increasing = 0;
  std::uint64_t v = 0;
  const auto deadline = std::chrono::steady_clock::now() + testsupport::hangGuard(std::chrono::seconds(120));
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    if (latest.takeLatest(v)) {
      if (v <= last) ++not_increasing;
      last = v;
      ++taken;
    } else if (finished) {
      break;
    } else if (std::chrono::steady_clock::now() > deadline) {
      break;
    }
  }
  producer.join();
  ASSERT_TRUE(done.load());
  EXPECT_EQ(not_increasing, 0u) << "latest-wins must never go back in time";
  EXPECT_EQ(taken + latest.staleDropped() + latest.fullDropped(), kItems);
  EXPECT_GT(taken, 0u);
}

TEST(LatestWins, DoesNotAllocate) {
  SpscRing<int, 8> ring;
  LatestWins<int> latest(ring);
  testsupport::AllocWatch watch;
  int out = 0;
  int stale = 0;
  for (int i = 0; i < 1000; ++i) {
    (void)latest.publish(i);
    (void)latest.publish(i);
    if (!latest.takeLatest(out, [&](const int&) { ++stale; })) ADD_FAILURE();
  }
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_EQ(stale, 1000);
}

}  // namespace
}  // namespace flyvo
