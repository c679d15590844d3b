#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <thread>

#include "alloc_counter.h"
#include "flyvo/core/pool.h"
#include "flyvo/core/spsc_ring.h"
#include "hang_guard.h"

namespace flyvo {
namespace {

static_assert(RingMessage<SlotId>, "slot ids must be able to cross threads through rings");

struct Payload {
  static inline int constructed = 0;
  Payload() { ++constructed; }
  std::uint64_t value = 0;
  std::uint64_t check = 0;
};

TEST(SlotPool, RefusePolicyCountsRefusals) {
  SlotPool<int> pool(3, PoolFullPolicy::kRefuse);
  EXPECT_EQ(pool.capacity(), 3u);
  auto a = pool.acquire();
  auto b = pool.acquire();
  auto c = pool.acquire();
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(pool.inUse(), 3u);
  EXPECT_NE(a->index, b->index);
  EXPECT_NE(b->index, c->index);
  EXPECT_NE(a->index, c->index);

  EXPECT_FALSE(pool.acquire().has_value());
  EXPECT_FALSE(pool.acquire().has_value());
  EXPECT_EQ(pool.refusedCount(), 2u);
  EXPECT_EQ(pool.evictedCount(), 0u);
  EXPECT_TRUE(pool.isLive(*a)) << "refusal must not disturb live slots";

  ASSERT_TRUE(pool.release(*b));
  EXPECT_EQ(pool.inUse(), 2u);
  auto d = pool.acquire();
  ASSERT_TRUE(d);
  EXPECT_EQ(d->index, b->index) << "the released slot is reused";
  EXPECT_NE(d->generation, b->generation);
  EXPECT_EQ(pool.get(*b), nullptr) << "a released id is stale";
  EXPECT_FALSE(pool.release(*b)) << "a stale id cannot release the new owner's slot";
  EXPECT_TRUE(pool.isLive(*d));
}

TEST(SlotPool, ReleaseRejectsDoubleAndForeignIds) {
  SlotPool<int> pool(2, PoolFullPolicy::kRefuse);
  auto a = pool.acquire();
  ASSERT_TRUE(a);
  *pool.get(*a) = 42;
  EXPECT_EQ(*pool.get(*a), 42);
  EXPECT_TRUE(pool.release(*a));
  EXPECT_FALSE(pool.release(*a));
  EXPECT_FALSE(pool.release(SlotId{}));
  EXPECT_FALSE(pool.release(SlotId{7, 0}));
  EXPECT_EQ(pool.get(SlotId{7, 0}), nullptr);
  EXPECT_EQ(pool.inUse(), 0u);
}

TEST(SlotPool, EvictOldestReclaimsInAcquisitionOrder) {
  SlotPool<int> pool(3, PoolFullPolicy::kEvictOldest);
  auto a = pool.acquire();
  auto b = pool.acquire();
  auto c = pool.acquire();
  ASSERT_TRUE(a && b && c);
  ASSERT_TRUE(pool.release(*b));
  auto d = pool.acquire();  // takes b's free slot, no eviction
  ASSERT_TRUE(d);
  EXPECT_EQ(pool.evictedCount(), 0u);

  SlotId evicted;
  auto e = pool.acquire(&evicted);  // live order is a, c, d: a goes
  ASSERT_TRUE(e);
  EXPECT_EQ(evicted, *a);
  EXPECT_EQ(e->index, a->index);
  EXPECT_EQ(pool.get(*a), nullptr);
  EXPECT_EQ(pool.evictedCount(), 1u);

  auto f = pool.acquire(&evicted);  // then c
  ASSERT_TRUE(f);
  EXPECT_EQ(evicted, *c);
  EXPECT_EQ(pool.evictedCount(), 2u);
  EXPECT_EQ(pool.refusedCount(), 0u);
  EXPECT_TRUE(pool.isLive(*d));
  EXPECT_TRUE(pool.isLive(*e));
  EXPECT_TRUE(pool.isLive(*f));
  EXPECT_EQ(pool.inUse(), 3u);

  ASSERT_TRUE(pool.release(*e));  // releasing the middle of the order keeps the list intact
  auto g = pool.acquire(&evicted);
  ASSERT_TRUE(g);
  EXPECT_EQ(pool.evictedCount(), 2u);
  auto h = pool.acquire(&evicted);
  ASSERT_TRUE(h);
  EXPECT_EQ(evicted, *d) << "oldest live after releasing e is d";
}

TEST(SlotPool, ConstructsSlotsOnceAndNeverAllocatesAfterwards) {
  Payload::constructed = 0;
  SlotPool<Payload> pool(16, PoolFullPolicy::kEvictOldest);
  EXPECT_EQ(Payload::constructed, 16);
  testsupport::AllocWatch watch;
  std::uint64_t sum = 0;
  for (int i = 0; i < 10000; ++i) {
    auto id = pool.acquire();
    if (!id) {
      ADD_FAILURE() << "acquire under kEvictOldest never fails";
      continue;
    }
    pool.get(*id)->value = static_cast<std::uint64_t>(i);
    sum += pool.get(*id)->value;
    if (i % 3 == 0) (void)pool.release(*id);
  }
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_EQ(Payload::constructed, 16) << "slots are reused, not rebuilt";
  EXPECT_GT(pool.evictedCount(), 0u);
  EXPECT_EQ(sum, 10000ull * 9999ull / 2);
}

// The intended cross-thread pattern: the owner fills slots and sends ids; the reader checks
// them and sends the ids back; only the owner releases.
TEST(SlotPool, IdsRoundTripBetweenThreadsThroughRings) {
  constexpr std::uint64_t kFrames = 200'000;
  SlotPool<Payload> pool(8, PoolFullPolicy::kRefuse);
  SpscRing<SlotId, 8> to_reader;
  SpscRing<SlotId, 8> to_owner;
  const auto deadline = std::chrono::steady_clock::now() + testsupport::hangGuard(std::chrono::seconds(120));

  std::uint64_t bad = 0;
  std::uint64_t seen = 0;
  std::thread reader([&] {
    SlotId id;
    std::uint64_t expected = 0;
    while (seen < kFrames && std::chrono::steady_clock::now() < deadline) {
      if (!to_reader.try_pop(id)) {
        std::this_thread::yield();
        continue;
      }
      // The reader only reads the slot's payload; the pool's bookkeeping is the owner's.
      const Payload* p = pool.get(id);
      if (p == nullptr || p->value != expected || p->check != ~expected) ++bad;
      ++expected;
      ++seen;
      while (!to_owner.try_push(id)) std::this_thread::yield();
    }
  });

  std::uint64_t sent = 0;
  std::uint64_t released = 0;
  std::uint64_t release_failures = 0;
  SlotId back;
  while (released < kFrames && std::chrono::steady_clock::now() < deadline) {
    while (to_owner.try_pop(back)) {
      if (!pool.release(back)) ++release_failures;
      ++released;
    }
    if (sent < kFrames) {
      if (auto id = pool.acquire()) {
        Payload* p = pool.get(*id);
        p->value = sent;
        p->check = ~sent;
        if (!to_reader.try_push(*id)) {
          ADD_FAILURE() << "ring of 8 cannot be full with a pool of 8";
          break;
        }
        ++sent;
        continue;
      }
    }
    std::this_thread::yield();
  }
  reader.join();
  ASSERT_EQ(released, kFrames) << "round trip hit its 120 s guard";
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(release_failures, 0u);
  EXPECT_EQ(pool.inUse(), 0u);
}

}  // namespace
}  // namespace flyvo
