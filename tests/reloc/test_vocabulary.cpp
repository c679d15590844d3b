#include <gtest/gtest.h>

#include <unistd.h>
#include <bitset>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "alloc_counter.h"
#include "flyvo/reloc/vocabulary.h"
#include "reloc_test_util.h"

namespace flyvo::reloc {
namespace {

using testing::makeClusteredSet;

int slowHamming(const OrbDescriptor& a, const OrbDescriptor& b) {
  int n = 0;
  for (int w = 0; w < 4; ++w)
    n += static_cast<int>(std::bitset<64>(a[static_cast<std::size_t>(w)] ^ b[static_cast<std::size_t>(w)]).count());
  return n;
}

std::string tempPath(const std::string& name) {
  return ::testing::TempDir() + "flyvo_reloc_" + std::to_string(::getpid()) + "_" + name;
}

class VocabularyTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    set_ = new testing::ClusteredSet(makeClusteredSet(20, 40, 200, 150, 12, 7));
    VocabularyTrainConfig c;
    c.k = 6;
    c.levels = 4;
    c.seed = 3;
    auto v = Vocabulary::train(set_->descriptors, set_->offsets, c);
    ASSERT_TRUE(v) << v.status().toString();
    voc_ = new Vocabulary(std::move(*v));
  }
  static void TearDownTestSuite() {
    delete voc_;
    delete set_;
  }
  static testing::ClusteredSet* set_;
  static Vocabulary* voc_;
};
testing::ClusteredSet* VocabularyTest::set_ = nullptr;
Vocabulary* VocabularyTest::voc_ = nullptr;

TEST(Hamming, MatchesBitCount) {
  testing::Rng rng{11};
  for (int i = 0; i < 1000; ++i) {
    const OrbDescriptor a = testing::randomDescriptor(rng), b = testing::randomDescriptor(rng);
    EXPECT_EQ(hammingDistance(a, b), slowHamming(a, b));
  }
  const OrbDescriptor zero{}, ones{~0ull, ~0ull, ~0ull, ~0ull};
  EXPECT_EQ(hammingDistance(zero, ones), 256);
  EXPECT_EQ(hammingDistance(ones, ones), 0);
}

TEST(VocabularyTrain, RejectsBadInput) {
  const auto set = makeClusteredSet(2, 5, 4, 20, 5, 1);
  VocabularyTrainConfig c;
  c.k = 1;
  auto v = Vocabulary::train(set.descriptors, set.offsets, c);
  ASSERT_FALSE(v);
  EXPECT_NE(v.status().message().find("k = 1"), std::string::npos) << v.status().message();
  c.k = 10;
  std::vector<std::uint32_t> bad_offsets{0, 10};
  v = Vocabulary::train(set.descriptors, bad_offsets, c);
  ASSERT_FALSE(v);
  EXPECT_NE(v.status().message().find("image_offsets"), std::string::npos) << v.status().message();
}

TEST_F(VocabularyTest, ShapeRespectsKAndL) {
  const VocabularyStats s = voc_->stats();
  EXPECT_EQ(s.k, 6);
  EXPECT_EQ(s.levels, 4);
  EXPECT_GT(s.words, 500);  // 800 true clusters; the tree has up to 6^4 = 1296 leaves
  EXPECT_LE(s.words, 1296);
  EXPECT_LE(s.deepest_leaf_level, 4);
  EXPECT_EQ(s.training_images, 200);
  EXPECT_EQ(s.training_descriptors, 200 * 150);
  for (int w = 0; w < voc_->words(); ++w) {
    EXPECT_GE(voc_->wordWeight(static_cast<WordId>(w)), 0.0f);
    // idf <= ln(N): every word is in at least one image.
    EXPECT_LE(voc_->wordWeight(static_cast<WordId>(w)), std::log(200.0f) + 1e-5f);
  }
}

TEST_F(VocabularyTest, TrainingIsDeterministicAndSeeded) {
  VocabularyTrainConfig c;
  c.k = 6;
  c.levels = 4;
  c.seed = 3;
  auto again = Vocabulary::train(set_->descriptors, set_->offsets, c);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->toBytes(), voc_->toBytes());
  c.seed = 4;
  auto other = Vocabulary::train(set_->descriptors, set_->offsets, c);
  ASSERT_TRUE(other);
  EXPECT_NE(other->toBytes(), voc_->toBytes());
}

TEST_F(VocabularyTest, ClusterMembersShareWords) {
  // Descriptors 12 bits from one centre should mostly share the centre's word, while those of
  // different centres (~128 bits apart) almost never do: the tree has learnt the clusters.
  // (The tree has more leaves than there are clusters, so some clusters are split in two.)
  testing::Rng rng{99};
  int same = 0, total = 0, collisions = 0, pairs = 0;
  for (std::size_t c = 0; c < set_->centres.size(); c += 7) {
    const WordId w = voc_->wordOf(set_->centres[c]);
    for (int j = 0; j < 10; ++j, ++total) same += voc_->wordOf(testing::flipBits(set_->centres[c], 12, rng)) == w;
    const std::size_t other = (c + 1 + static_cast<std::size_t>(rng.below(500))) % set_->centres.size();
    collisions += voc_->wordOf(set_->centres[other]) == w;
    ++pairs;
  }
  EXPECT_GT(same, total * 7 / 10) << same << " of " << total;
  EXPECT_LE(collisions, pairs / 50) << collisions << " of " << pairs;
}

TEST_F(VocabularyTest, TransformIsNormalisedSortedDeterministic) {
  const std::span<const OrbDescriptor> img(set_->descriptors.data(), 150);
  BowVector a(300), b(300);
  FeatureVector fa(300), fb(300);
  ASSERT_TRUE(voc_->transform(img, &a, &fa, 2));
  ASSERT_TRUE(voc_->transform(img, &b, &fb, 2));
  ASSERT_GT(a.size(), 10);
  double sum = 0.0;
  for (int i = 0; i < a.size(); ++i) {
    sum += static_cast<double>(a[i].weight);
    EXPECT_GT(a[i].weight, 0.0f);
    if (i > 0) {
      EXPECT_LT(a[i - 1].word, a[i].word);
    }
    EXPECT_EQ(a[i].word, b[i].word);
    EXPECT_EQ(a[i].weight, b[i].weight);
  }
  EXPECT_NEAR(sum, 1.0, 1e-5);
  EXPECT_EQ(a.size(), b.size());
  ASSERT_EQ(fa.size(), 150);
  EXPECT_EQ(fa.level(), 2);
  for (int i = 0; i < fa.size(); ++i) {
    EXPECT_EQ(fa[i].node, fb[i].node);
    EXPECT_EQ(fa[i].feature, fb[i].feature);
    EXPECT_LE(voc_->nodeLevel(fa[i].node), 2);
    if (i > 0) {
      EXPECT_TRUE(fa[i - 1].node < fa[i].node || (fa[i - 1].node == fa[i].node && fa[i - 1].feature < fa[i].feature));
    }
  }
  EXPECT_NEAR(l1Score(a, b), 1.0, 1e-5);
}

TEST_F(VocabularyTest, TransformAllocatesNothing) {
  const std::span<const OrbDescriptor> img(set_->descriptors.data(), 150);
  BowVector bow(300);
  FeatureVector fv(300);
  ASSERT_TRUE(voc_->transform(img, &bow, &fv, 2));  // warm-up
  testsupport::AllocWatch watch;
  for (int r = 0; r < 20; ++r) {
    const std::span<const OrbDescriptor> other(set_->descriptors.data() + 150 * r, 150);
    Status s = voc_->transform(other, &bow, &fv, 3);
    EXPECT_TRUE(s.isOk());
  }
  EXPECT_EQ(watch.allocations(), 0u);
}

TEST_F(VocabularyTest, TransformRejectsSmallBuffers) {
  const std::span<const OrbDescriptor> img(set_->descriptors.data(), 150);
  BowVector small(100);
  Status s = voc_->transform(img, &small);
  EXPECT_EQ(s.code(), Errc::kFull);
  EXPECT_NE(s.message().find("capacity 100"), std::string::npos) << s.message();
  BowVector bow(150);
  FeatureVector fv(150);
  s = voc_->transform(img, &bow, &fv, 9);
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("direct_level"), std::string::npos) << s.message();
}

TEST_F(VocabularyTest, FileRoundTrip) {
  const std::string path = tempPath("roundtrip.bin");
  ASSERT_TRUE(voc_->save(path));
  auto loaded = Vocabulary::load(path);
  ASSERT_TRUE(loaded) << loaded.status().toString();
  EXPECT_EQ(loaded->toBytes(), voc_->toBytes());
  EXPECT_EQ(loaded->words(), voc_->words());
  EXPECT_EQ(loaded->nodes(), voc_->nodes());
  const std::span<const OrbDescriptor> img(set_->descriptors.data() + 300, 150);
  BowVector a(150), b(150);
  ASSERT_TRUE(voc_->transform(img, &a));
  ASSERT_TRUE(loaded->transform(img, &b));
  ASSERT_EQ(a.size(), b.size());
  for (int i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].word, b[i].word);
    EXPECT_EQ(a[i].weight, b[i].weight);
  }
  std::remove(path.c_str());
}

TEST_F(VocabularyTest, RejectsBitFlip) {
  std::vector<std::uint8_t> bytes = voc_->toBytes();
  // One flipped bit anywhere in the tree, descriptors or weights is caught by the checksum.
  for (std::size_t pos : {std::size_t{60}, bytes.size() / 2, bytes.size() - 20}) {
    std::vector<std::uint8_t> bad = bytes;
    bad[pos] ^= 0x10;
    auto v = Vocabulary::fromBytes(bad, "flipped.bin");
    ASSERT_FALSE(v) << "flip at " << pos;
    EXPECT_EQ(v.status().code(), Errc::kCorrupt);
    EXPECT_NE(v.status().message().find("checksum check failed"), std::string::npos) << v.status().message();
    EXPECT_NE(v.status().message().find("flipped.bin"), std::string::npos);
  }
}

TEST_F(VocabularyTest, RejectsTruncated) {
  const std::string path = tempPath("truncated.bin");
  std::vector<std::uint8_t> bytes = voc_->toBytes();
  {
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size() - 1000));
  }
  auto v = Vocabulary::load(path);
  ASSERT_FALSE(v);
  EXPECT_EQ(v.status().code(), Errc::kCorrupt);
  EXPECT_NE(v.status().message().find("size check failed"), std::string::npos) << v.status().message();
  EXPECT_NE(v.status().message().find("truncated"), std::string::npos) << v.status().message();
  EXPECT_NE(v.status().message().find(path), std::string::npos);
  // Cut inside the header.
  auto h = Vocabulary::fromBytes(std::span<const std::uint8_t>(bytes.data(), 20), "short.bin");
  ASSERT_FALSE(h);
  EXPECT_NE(h.status().message().find("truncated header"), std::string::npos) << h.status().message();
  std::remove(path.c_str());
}

TEST_F(VocabularyTest, RejectsForeignAndNewerFiles) {
  // A PNG signature, then text: not ours.
  const std::vector<std::uint8_t> png{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R'};
  auto v = Vocabulary::fromBytes(png, "image.png");
  ASSERT_FALSE(v);
  EXPECT_EQ(v.status().code(), Errc::kUnsupported);
  EXPECT_NE(v.status().message().find("magic check failed"), std::string::npos) << v.status().message();
  const std::string text = "# ORBvoc.txt\n10 6 0 0\n";
  v = Vocabulary::fromBytes(
      std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()), "ORBvoc.txt");
  ASSERT_FALSE(v);
  EXPECT_NE(v.status().message().find("not a flyvo vocabulary"), std::string::npos);
  std::vector<std::uint8_t> bytes = voc_->toBytes();
  bytes[8] = 2;  // version 2
  v = Vocabulary::fromBytes(bytes, "future.bin");
  ASSERT_FALSE(v);
  EXPECT_NE(v.status().message().find("version check failed: file version 2"), std::string::npos)
      << v.status().message();
  auto missing = Vocabulary::load(tempPath("does_not_exist.bin"));
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.status().code(), Errc::kNotFound);
}

}  // namespace
}  // namespace flyvo::reloc
