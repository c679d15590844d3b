#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/reloc/keyframe_database.h"
#include "reloc_test_util.h"

namespace flyvo::reloc {
namespace {

constexpr int kPlaces = 10;
constexpr int kPerImage = 200;

class DatabaseTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // 100 training images of 10 places; the test images are fresh draws from the same places.
    const auto train = testing::makeClusteredSet(kPlaces, 60, 100, kPerImage, 12, 21);
    VocabularyTrainConfig c;
    c.k = 8;
    c.levels = 4;
    auto v = Vocabulary::train(train.descriptors, train.offsets, c);
    ASSERT_TRUE(v) << v.status().toString();
    voc_ = new Vocabulary(std::move(*v));
    // Same generator seed: the same centres, new noise from the second 100 images on.
    const auto more = testing::makeClusteredSet(kPlaces, 60, 200, kPerImage, 12, 21);
    images_ = new std::vector<BowVector>();
    for (int i = 100; i < 200; ++i) {
      BowVector b(kPerImage);
      std::span<const OrbDescriptor> d(more.descriptors.data() + more.offsets[static_cast<std::size_t>(i)], kPerImage);
      ASSERT_TRUE(voc_->transform(d, &b));
      images_->push_back(std::move(b));  // image j = i - 100 shows place j % kPlaces
    }
    // Another "world": different centres altogether.
    const auto alien = testing::makeClusteredSet(kPlaces, 60, 20, kPerImage, 12, 999);
    alien_ = new std::vector<BowVector>();
    for (int i = 0; i < 20; ++i) {
      BowVector b(kPerImage);
      std::span<const OrbDescriptor> d(alien.descriptors.data() + alien.offsets[static_cast<std::size_t>(i)],
                                       kPerImage);
      ASSERT_TRUE(voc_->transform(d, &b));
      alien_->push_back(std::move(b));
    }
  }
  static void TearDownTestSuite() {
    delete voc_;
    delete images_;
    delete alien_;
  }
  static std::unique_ptr<KeyframeDatabase> makeDb(int max_keyframes, int max_postings,
                                                  EvictionPolicy policy = EvictionPolicy::kEvictOldest) {
    auto db = KeyframeDatabase::create({.word_count = voc_->words(),
                                        .max_keyframes = max_keyframes,
                                        .max_postings = max_postings,
                                        .eviction = policy});
    EXPECT_TRUE(db) << db.status().toString();
    return std::move(*db);
  }
  static const BowVector& img(int j) { return (*images_)[static_cast<std::size_t>(j)]; }

  static Vocabulary* voc_;
  static std::vector<BowVector>* images_;
  static std::vector<BowVector>* alien_;
};
Vocabulary* DatabaseTest::voc_ = nullptr;
std::vector<BowVector>* DatabaseTest::images_ = nullptr;
std::vector<BowVector>* DatabaseTest::alien_ = nullptr;

double denseL1Score(const BowVector& a, const BowVector& b) {
  std::map<WordId, double> diff;
  for (const BowEntry& e : a) diff[e.word] += static_cast<double>(e.weight);
  for (const BowEntry& e : b) diff[e.word] -= static_cast<double>(e.weight);
  double l1 = 0.0;
  for (const auto& [w, d] : diff) l1 += std::abs(d);
  return 1.0 - 0.5 * l1;
}

TEST_F(DatabaseTest, ScoreIsDbow2L1) {
  for (int j = 0; j < 20; ++j) {
    EXPECT_NEAR(l1Score(img(0), img(j)), denseL1Score(img(0), img(j)), 1e-5) << j;
  }
  auto db = makeDb(100, 100 * kPerImage);
  for (int j = 0; j < 20; ++j) ASSERT_TRUE(db->add(static_cast<KeyframeId>(j), j * 1000, img(j)));
  std::array<QueryResult, 20> out{};
  const int n = db->query(img(3), QueryParams{}, out);
  ASSERT_GT(n, 0);
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(out[static_cast<std::size_t>(i)].score,
                denseL1Score(img(3), img(static_cast<int>(out[static_cast<std::size_t>(i)].id))), 1e-5);
    if (i > 0) {
      EXPECT_GE(out[static_cast<std::size_t>(i - 1)].score, out[static_cast<std::size_t>(i)].score);
    }
  }
}

TEST_F(DatabaseTest, SelfScoresOneSamePlaceBeatsOtherPlaces) {
  auto db = makeDb(100, 100 * kPerImage);
  for (int j = 0; j < 50; ++j) ASSERT_TRUE(db->add(static_cast<KeyframeId>(j), j, img(j)));
  std::array<QueryResult, 5> out{};
  ASSERT_EQ(db->query(img(7), QueryParams{}, out), 5);
  EXPECT_EQ(out[0].id, 7u);
  EXPECT_NEAR(out[0].score, 1.0f, 1e-5f);
  EXPECT_EQ(out[0].common_words, img(7).size());
  // A new view of place 7 % 10: its best matches are the database views of that place.
  QueryParams p;
  ASSERT_EQ(db->query(img(57), p, out), 5);
  for (const QueryResult& r : out) EXPECT_EQ(r.id % kPlaces, 7u) << r.id << " score " << r.score;
  EXPECT_GT(out[0].score, 0.3f);
  // max_id leaves the recent keyframes out.
  p.max_id = 20;
  ASSERT_GT(db->query(img(57), p, out), 0);
  EXPECT_LE(out[0].id, 20u);
  EXPECT_EQ(out[0].id % kPlaces, 7u);
}

TEST_F(DatabaseTest, UnrelatedImageryScoresLow) {
  auto db = makeDb(100, 100 * kPerImage);
  for (int j = 0; j < 100; ++j) ASSERT_TRUE(db->add(static_cast<KeyframeId>(j), j, img(j)));
  std::array<QueryResult, 1> out{};
  float worst_related = 1.0f;
  float best_alien = 0.0f;
  for (const BowVector& a : *alien_)
    if (db->query(a, QueryParams{}, out) > 0) best_alien = std::max(best_alien, out[0].score);
  for (int j = 0; j < 10; ++j) {
    // Leave the image itself out by querying a database without it: use max_id-free check of
    // the second best, which is a different view of the same place.
    std::array<QueryResult, 2> two{};
    ASSERT_EQ(db->query(img(j), QueryParams{}, two), 2);
    worst_related = std::min(worst_related, two[1].score);
  }
  EXPECT_LT(best_alien, 0.1f);
  EXPECT_GT(worst_related, 3.0f * best_alien);
}

TEST_F(DatabaseTest, IslandsGroupNeighbouringIds) {
  auto db = makeDb(100, 100 * kPerImage);
  // Give the views of one place consecutive ids: place p's views get ids 100 p + 0..9.
  for (int j = 0; j < 100; ++j) {
    const KeyframeId id = static_cast<KeyframeId>((j % kPlaces) * 100 + j / kPlaces);
    ASSERT_TRUE(db->add(id, static_cast<std::int64_t>(id) * 1'000'000, img(j)));
  }
  BowVector q(kPerImage);
  const auto fresh = testing::makeClusteredSet(kPlaces, 60, 204, kPerImage, 12, 21);
  std::span<const OrbDescriptor> d(fresh.descriptors.data() + fresh.offsets[203], kPerImage);  // place 3
  ASSERT_TRUE(voc_->transform(d, &q));
  std::array<Island, 3> islands{};
  QueryParams p;
  p.min_score = 0.05f;
  const int n = db->queryIslands(q, p, IslandParams{}, islands);
  ASSERT_GE(n, 1);
  EXPECT_EQ(islands[0].first_id, 300u);
  EXPECT_EQ(islands[0].last_id, 309u);
  EXPECT_EQ(islands[0].members, 10);
  EXPECT_GE(islands[0].best_id, 300u);
  EXPECT_LE(islands[0].best_id, 309u);
  if (n > 1) {
    EXPECT_GT(islands[0].score, 3.0f * islands[1].score);
  }
  // The same grouping by time stamps (1 ms apart within a place, 100 ms between places).
  IslandParams by_time;
  by_time.max_gap_ns = 2'000'000;
  ASSERT_GE(db->queryIslands(q, p, by_time, islands), 1);
  EXPECT_EQ(islands[0].first_id, 300u);
  EXPECT_EQ(islands[0].last_id, 309u);
  // Gap 0: every keyframe is its own island.
  IslandParams single;
  single.max_id_gap = 0;
  ASSERT_GE(db->queryIslands(q, p, single, islands), 1);
  EXPECT_EQ(islands[0].members, 1);
}

TEST_F(DatabaseTest, EvictsOldestWhenSlotsRunOut) {
  auto db = makeDb(10, 100 * kPerImage);
  std::array<KeyframeId, 4> evicted{};
  int n_evicted = 0;
  for (int j = 0; j < 15; ++j) {
    ASSERT_TRUE(db->add(static_cast<KeyframeId>(j), j, img(j), evicted, &n_evicted));
    EXPECT_EQ(n_evicted, j < 10 ? 0 : 1);
    if (j >= 10) {
      EXPECT_EQ(evicted[0], static_cast<KeyframeId>(j - 10));
    }
  }
  EXPECT_EQ(db->size(), 10);
  for (int j = 0; j < 5; ++j) EXPECT_FALSE(db->contains(static_cast<KeyframeId>(j)));
  for (int j = 5; j < 15; ++j) EXPECT_TRUE(db->contains(static_cast<KeyframeId>(j)));
  std::array<QueryResult, 10> out{};
  const int n = db->query(img(2), QueryParams{}, out);
  for (int i = 0; i < n; ++i) EXPECT_GE(out[static_cast<std::size_t>(i)].id, 5u);
}

TEST_F(DatabaseTest, EvictsOldestWhenPostingsRunOut) {
  // Room for about three keyframes' postings.
  const int budget = img(0).size() + img(1).size() + img(2).size() + 5;
  auto db = makeDb(100, budget);
  for (int j = 0; j < 8; ++j) ASSERT_TRUE(db->add(static_cast<KeyframeId>(j), j, img(j)));
  EXPECT_TRUE(db->contains(7));
  EXPECT_FALSE(db->contains(0));
  EXPECT_LE(db->size(), 3);
  EXPECT_GE(db->freePostings(), 0);
  // Removing everything returns every posting.
  for (int j = 0; j < 8; ++j) (void)db->remove(static_cast<KeyframeId>(j));
  EXPECT_EQ(db->size(), 0);
  EXPECT_EQ(db->freePostings(), budget);
}

TEST_F(DatabaseTest, RejectPolicyAndBadInput) {
  auto db = makeDb(2, 100 * kPerImage, EvictionPolicy::kReject);
  ASSERT_TRUE(db->add(1, 0, img(0)));
  ASSERT_TRUE(db->add(2, 0, img(1)));
  Status s = db->add(3, 0, img(2));
  EXPECT_EQ(s.code(), Errc::kFull);
  EXPECT_NE(s.message().find("eviction is off"), std::string::npos) << s.message();
  s = db->add(2, 0, img(2));
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("already"), std::string::npos) << s.message();
  EXPECT_TRUE(db->remove(1));
  EXPECT_FALSE(db->remove(1));
  EXPECT_TRUE(db->add(3, 0, img(2)));
  KeyframeDatabaseConfig bad;
  bad.word_count = 0;
  auto r = KeyframeDatabase::create(bad);
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("word_count"), std::string::npos);
  // A vocabulary mismatch: words beyond the database's word count.
  KeyframeDatabaseConfig tiny;
  tiny.word_count = 5;
  auto small = KeyframeDatabase::create(tiny);
  ASSERT_TRUE(small);
  s = (*small)->add(1, 0, img(0));
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("vocabulary has 5"), std::string::npos) << s.message();
}

TEST_F(DatabaseTest, AddQueryRemoveAllocateNothing) {
  auto db = makeDb(40, 40 * kPerImage);
  std::array<QueryResult, 10> out{};
  std::array<Island, 4> islands{};
  std::array<KeyframeId, 4> evicted{};
  int n_evicted = 0;
  // Warm-up is construction only: the very first add must not allocate either.
  // gtest assertions allocate, so results are tallied inside the watched loop and checked after.
  int adds_ok = 0, queries_hit = 0, islands_hit = 0, removes_ok = 0;
  testsupport::AllocWatch watch;
  for (int j = 0; j < 100; ++j) {
    Status s = db->add(static_cast<KeyframeId>(j), j, img(j), evicted, &n_evicted);  // evicts from j = 40 on
    adds_ok += s.isOk();
    queries_hit += db->query(img(j), QueryParams{}, out) > 0 && out[0].id == static_cast<KeyframeId>(j);
    islands_hit += db->queryIslands(img((j * 3) % 100), QueryParams{}, IslandParams{}, islands) > 0;
    if (j % 5 == 4) removes_ok += db->remove(static_cast<KeyframeId>(j - 1));
  }
  const std::uint64_t allocations = watch.allocations();
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(adds_ok, 100);
  EXPECT_EQ(queries_hit, 100);  // each new keyframe is its own best match
  EXPECT_GT(islands_hit, 50);
  EXPECT_EQ(removes_ok, 20);
  EXPECT_EQ(db->size(), 39);  // full at 40, then the last removal (id 98)
}

}  // namespace
}  // namespace flyvo::reloc
