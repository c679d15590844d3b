#include <algorithm>
#include <cstdio>
#include <span>
#include <vector>

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "alloc_counter.h"
#include "flyvo/reloc/orb.h"
#include "reloc_test_util.h"

namespace flyvo::reloc {
namespace {

// A cluttered synthetic scene: random filled rectangles and circles, blurred a little.
cv::Mat makeScene(int w, int h, std::uint64_t seed) {
  testing::Rng rng{seed};
  cv::Mat img(h, w, CV_8UC1, cv::Scalar(128));
  for (int i = 0; i < 400; ++i) {
    const int x = rng.below(w), y = rng.below(h), s = 4 + rng.below(30);
    const cv::Scalar c(rng.below(256));
    if (i % 2 == 0) {
      cv::rectangle(img, cv::Rect(x, y, s, s / 2 + 2), c, cv::FILLED);
    } else {
      cv::circle(img, cv::Point(x, y), s / 2, c, cv::FILLED);
    }
  }
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.8);
  return img;
}

ImageView8 view(const cv::Mat& m) {
  return {m.ptr<std::uint8_t>(), m.cols, m.rows, static_cast<std::ptrdiff_t>(m.step[0])};
}

std::unique_ptr<OrbExtractor> makeExtractor(int max_features, int w = 640, int h = 480) {
  auto e = OrbExtractor::create({.max_features = max_features, .width = w, .height = h});
  EXPECT_TRUE(e) << e.status().toString();
  return std::move(*e);
}

TEST(OrbExtractor, FillsToFixedCountKeepingGivenCorners) {
  const cv::Mat img = makeScene(640, 480, 1);
  auto ex = makeExtractor(300);
  const std::vector<Corner> given{{100.0f, 100.0f}, {5.0f, 5.0f}, {320.5f, 240.0f}, {630.0f, 200.0f}, {400.0f, 300.0f}};
  OrbFeatures out(300);
  ASSERT_TRUE(ex->extract(view(img), given, &out));
  EXPECT_EQ(out.size(), 300);
  ASSERT_EQ(out.descriptors.size(), out.features.size());
  int n_given = 0;
  std::vector<bool> seen(given.size(), false);
  for (const OrbFeature& f : out.features) {
    if (f.given_index < 0) continue;
    ++n_given;
    ASSERT_LT(f.given_index, static_cast<int>(given.size()));
    seen[static_cast<std::size_t>(f.given_index)] = true;
    EXPECT_FLOAT_EQ(f.x, given[static_cast<std::size_t>(f.given_index)].x);
    EXPECT_FLOAT_EQ(f.y, given[static_cast<std::size_t>(f.given_index)].y);
    EXPECT_EQ(f.level, 0);
  }
  // The two corners inside the 31-px ORB border are skipped, the other three described.
  EXPECT_EQ(n_given, 3);
  EXPECT_TRUE(seen[0]);
  EXPECT_FALSE(seen[1]);
  EXPECT_TRUE(seen[2]);
  EXPECT_FALSE(seen[3]);
  EXPECT_TRUE(seen[4]);
  // Extra corners do not duplicate given ones.
  for (const OrbFeature& f : out.features) {
    if (f.given_index >= 0) continue;
    for (const Corner& g : given) EXPECT_GE(std::hypot(f.x - g.x, f.y - g.y), 3.0f);
  }
}

TEST(OrbExtractor, DeterministicAndShiftInvariant) {
  const cv::Mat img = makeScene(640, 480, 2);
  auto ex = makeExtractor(200);
  const std::vector<Corner> given{{200.0f, 150.0f}, {300.0f, 260.0f}};
  OrbFeatures a(200), b(200);
  ASSERT_TRUE(ex->extract(view(img), given, &a));
  ASSERT_TRUE(ex->extract(view(img), given, &b));
  ASSERT_EQ(a.size(), b.size());
  for (int i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.descriptors[static_cast<std::size_t>(i)], b.descriptors[static_cast<std::size_t>(i)]);
    EXPECT_EQ(a.features[static_cast<std::size_t>(i)].x, b.features[static_cast<std::size_t>(i)].x);
  }
  // The same scene shifted by (13, 7) px: the descriptor at the shifted corner is the same.
  cv::Mat shifted(480, 640, CV_8UC1, cv::Scalar(128));
  img(cv::Rect(0, 0, 640 - 13, 480 - 7)).copyTo(shifted(cv::Rect(13, 7, 640 - 13, 480 - 7)));
  const std::vector<Corner> moved{{213.0f, 157.0f}, {313.0f, 267.0f}};
  OrbFeatures c(200);
  ASSERT_TRUE(ex->extract(view(shifted), moved, &c));
  for (int g = 0; g < 2; ++g) {
    const OrbDescriptor* da = nullptr;
    const OrbDescriptor* dc = nullptr;
    for (int i = 0; i < a.size(); ++i)
      if (a.features[static_cast<std::size_t>(i)].given_index == g) da = &a.descriptors[static_cast<std::size_t>(i)];
    for (int i = 0; i < c.size(); ++i)
      if (c.features[static_cast<std::size_t>(i)].given_index == g) dc = &c.descriptors[static_cast<std::size_t>(i)];
    ASSERT_NE(da, nullptr);
    ASSERT_NE(dc, nullptr);
    EXPECT_EQ(hammingDistance(*da, *dc), 0) << "corner " << g;
  }
  // Different corners have clearly different descriptors.
  EXPECT_GT(hammingDistance(a.descriptors[0], a.descriptors[1]), 30);
}

// The relocaliser's keyframe set-up: extra corners from level 1 up only, the given corners at
// level 0, still filled to the fixed count.
TEST(OrbExtractor, ExtraCornersFromAHigherLevelOnly) {
  const cv::Mat img = makeScene(640, 480, 4);
  OrbExtractorConfig c{
      .max_features = 200, .levels = 3, .scale_factor = 2.0f, .extra_min_level = 1, .width = 640, .height = 480};
  auto e = OrbExtractor::create(c);
  ASSERT_TRUE(e) << e.status().toString();
  const std::vector<Corner> given{{100.0f, 100.0f}, {320.0f, 240.0f}};
  OrbFeatures a(200), b(200);
  ASSERT_TRUE((*e)->extract(view(img), given, &a));
  ASSERT_TRUE((*e)->extract(view(img), given, &b));
  EXPECT_EQ(a.size(), 200);
  int n_given = 0;
  int per_level[3] = {0, 0, 0};
  for (const OrbFeature& f : a.features) {
    ASSERT_GE(f.level, 0);
    ASSERT_LT(f.level, 3);
    if (f.given_index >= 0) {
      ++n_given;
      EXPECT_EQ(f.level, 0);
    } else {
      ++per_level[f.level];
    }
  }
  EXPECT_EQ(n_given, 2);
  EXPECT_EQ(per_level[0], 0);
  EXPECT_GT(per_level[1], 0);
  EXPECT_GT(per_level[2], 0);
  ASSERT_EQ(a.size(), b.size());
  for (int i = 0; i < a.size(); ++i)
    EXPECT_EQ(a.descriptors[static_cast<std::size_t>(i)], b.descriptors[static_cast<std::size_t>(i)]);

  // A longer chain (two resamplings at 1.2) starts the extras at its level too.
  OrbExtractorConfig c8 = c;
  c8.levels = 8;
  c8.scale_factor = 1.2f;
  c8.extra_min_level = 2;
  auto e8 = OrbExtractor::create(c8);
  ASSERT_TRUE(e8) << e8.status().toString();
  OrbFeatures d(200);
  ASSERT_TRUE((*e8)->extract(view(img), given, &d));
  EXPECT_EQ(d.size(), 200);
  int at_level2 = 0;
  for (const OrbFeature& f : d.features) {
    if (f.given_index >= 0) continue;
    EXPECT_GE(f.level, 2);
    at_level2 += f.level == 2;
  }
  EXPECT_GT(at_level2, 0);

  c.extra_min_level = 3;  // no level left to detect on
  auto bad = OrbExtractor::create(c);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.status().message().find("extra_min_level"), std::string::npos);
}

TEST(OrbExtractor, RejectsBadConfigAndInput) {
  OrbExtractorConfig c;
  c.width = 640;
  c.height = 480;
  c.max_features = 0;
  auto e = OrbExtractor::create(c);
  ASSERT_FALSE(e);
  EXPECT_NE(e.status().message().find("max_features"), std::string::npos);
  c.max_features = 100;
  c.width = 20;
  e = OrbExtractor::create(c);
  ASSERT_FALSE(e);
  EXPECT_NE(e.status().message().find("image size"), std::string::npos);

  auto ex = makeExtractor(100);
  const cv::Mat small = makeScene(320, 240, 3);
  OrbFeatures out(100);
  Status s = ex->extract(view(small), {}, &out);
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("configured for 640x480"), std::string::npos) << s.message();
  OrbFeatures tiny(10);
  s = ex->extract(view(makeScene(640, 480, 3)), {}, &tiny);
  EXPECT_EQ(s.code(), Errc::kFull);
}

// extract() allocates nothing, from its first call on, with and without given corners and on
// both pyramids (the queries' bilinear 8 x 1.2, the keyframes' half-sampled 3 x 2).
TEST(OrbExtractor, ExtractAllocatesNothing) {
  const cv::Mat img = makeScene(640, 480, 5);
  const std::vector<Corner> given{{100.0f, 100.0f}, {320.0f, 240.0f}, {500.5f, 400.25f}};
  for (const bool keyframe : {false, true}) {
    OrbExtractorConfig c;
    c.max_features = 500;
    c.width = 640;
    c.height = 480;
    if (keyframe) {
      c.levels = 3;
      c.scale_factor = 2.0f;
      c.extra_min_level = 1;
    }
    auto e = OrbExtractor::create(c);
    ASSERT_TRUE(e) << e.status().toString();
    OrbFeatures out(c.max_features);
    for (int run = 0; run < 2; ++run) {
      testsupport::AllocWatch w;
      ASSERT_TRUE(
          (*e)->extract(view(img), run == 0 ? std::span<const Corner>(given) : std::span<const Corner>(), &out));
      EXPECT_EQ(w.allocations(), 0u) << (keyframe ? "keyframe" : "query") << " run " << run;
      EXPECT_EQ(out.size(), c.max_features);
    }
  }
}

// The steering: the scene turned by 90 degrees (exactly, pixel for pixel) gives nearly the
// same descriptor at the same corner; the orientation bins are 12 degrees wide and 90 is 7.5
// of them, so the pattern is steered 6 degrees off at worst.
TEST(OrbExtractor, SteeredDescriptorsFollowARotation) {
  const cv::Mat img = makeScene(480, 480, 6);
  cv::Mat turned;
  cv::rotate(img, turned, cv::ROTATE_90_CLOCKWISE);  // (x, y) -> (479 - y, x)
  auto ex = makeExtractor(300, 480, 480);
  OrbFeatures a(300), b(300);
  ASSERT_TRUE(ex->extract(view(img), {}, &a));
  std::vector<Corner> given, moved;
  for (int i = 0; i < a.size() && given.size() < 40; ++i) {
    const OrbFeature& f = a.features[static_cast<std::size_t>(i)];
    if (f.level != 0 || f.x < 60 || f.y < 60 || f.x > 420 || f.y > 420) continue;
    given.push_back({f.x, f.y});
    moved.push_back({479.0f - f.y, f.x});
  }
  ASSERT_GE(given.size(), 20u);
  ASSERT_TRUE(ex->extract(view(img), given, &a));
  ASSERT_TRUE(ex->extract(view(turned), moved, &b));
  std::vector<int> same, other;
  for (std::size_t g = 0; g < given.size(); ++g) {
    ASSERT_EQ(a.features[g].given_index, static_cast<int>(g));
    ASSERT_EQ(b.features[g].given_index, static_cast<int>(g));
    same.push_back(hammingDistance(a.descriptors[g], b.descriptors[g]));
    other.push_back(hammingDistance(a.descriptors[g], b.descriptors[(g + 1) % given.size()]));
  }
  std::sort(same.begin(), same.end());
  std::sort(other.begin(), other.end());
  const int median_same = same[same.size() / 2];
  const int median_other = other[other.size() / 2];
  std::printf("90-degree turn: median Hamming distance %d at the same corner, %d between corners\n", median_same,
              median_other);
  EXPECT_LT(median_same, 40);
  EXPECT_GT(median_other, 3 * median_same);
}

// A scene of our own making (integers only, no OpenCV drawing), so the same bytes on every
// platform: value noise over 16-px cells plus hard-edged boxes.
Image8 integerScene(int w, int h, std::uint64_t seed) {
  testing::Rng rng{seed};
  const int cw = w / 16 + 2, ch = h / 16 + 2;
  std::vector<int> grid(static_cast<std::size_t>(cw * ch));
  for (int& v : grid) v = rng.below(256);
  Image8 img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int gx = x / 16, gy = y / 16, fx = x % 16, fy = y % 16;
      const auto at = [&](int i, int j) { return grid[static_cast<std::size_t>(j * cw + i)]; };
      const int top = at(gx, gy) * (16 - fx) + at(gx + 1, gy) * fx;
      const int bot = at(gx, gy + 1) * (16 - fx) + at(gx + 1, gy + 1) * fx;
      img.data()[y * w + x] = static_cast<std::uint8_t>((top * (16 - fy) + bot * fy) >> 8);
    }
  for (int i = 0; i < 300; ++i) {
    const int x0 = rng.below(w), y0 = rng.below(h), bw = 3 + rng.below(20), bh = 3 + rng.below(20);
    const auto v = static_cast<std::uint8_t>(rng.below(256));
    for (int y = y0; y < std::min(h, y0 + bh); ++y)
      for (int x = x0; x < std::min(w, x0 + bw); ++x) img.data()[y * w + x] = v;
  }
  return img;
}

std::uint64_t fnv1a(std::uint64_t h, const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 0x100000001B3ull;
  return h;
}

std::uint64_t featureHash(const OrbFeatures& f) {
  std::uint64_t h = 0xCBF29CE484222325ull;
  for (int i = 0; i < f.size(); ++i) {
    const OrbFeature& o = f.features[static_cast<std::size_t>(i)];
    h = fnv1a(h, &o.x, sizeof o.x);
    h = fnv1a(h, &o.y, sizeof o.y);
    h = fnv1a(h, &o.angle_deg, sizeof o.angle_deg);
    h = fnv1a(h, &o.response, sizeof o.response);
    h = fnv1a(h, &o.level, sizeof o.level);
    h = fnv1a(h, &o.given_index, sizeof o.given_index);
    h = fnv1a(h, f.descriptors[static_cast<std::size_t>(i)].data(), sizeof(OrbDescriptor));
  }
  return h;
}

// The features and bits are a function of the image alone: the same hash on x86-64 and
// aarch64 (the qemu suite runs this too), with SSE2, NEON or the scalar kernels. A change to
// the extractor that is meant to change its output changes these constants, and the shipped
// vocabulary has to be retrained with it (data/vocab/README.md).
TEST(OrbExtractor, SameFeaturesAndBitsOnEveryPlatform) {
  const Image8 img = integerScene(752, 480, 7);
  OrbExtractorConfig q;
  q.max_features = 1000;
  q.width = 752;
  q.height = 480;
  OrbExtractorConfig k = q;
  k.max_features = 500;
  k.levels = 3;
  k.scale_factor = 2.0f;
  k.extra_min_level = 1;
  std::vector<Corner> given;
  for (int i = 0; i < 300; ++i)
    given.push_back(
        {40.0f + static_cast<float>((i * 37) % 670) + 0.25f, 40.0f + static_cast<float>((i * 53) % 400) + 0.5f});
  auto eq = OrbExtractor::create(q);
  auto ek = OrbExtractor::create(k);
  ASSERT_TRUE(eq && ek);
  OrbFeatures fq(q.max_features), fk(k.max_features);
  ASSERT_TRUE((*eq)->extract(img.view(), {}, &fq));
  ASSERT_TRUE((*ek)->extract(img.view(), given, &fk));
  EXPECT_EQ(fq.size(), 1000);
  EXPECT_EQ(fk.size(), 500);
  std::printf("query features hash %016llx, keyframe features hash %016llx\n",
              static_cast<unsigned long long>(featureHash(fq)), static_cast<unsigned long long>(featureHash(fk)));
  EXPECT_EQ(featureHash(fq), 0xfc38c225f284c554ull);
  EXPECT_EQ(featureHash(fk), 0x9969b568047d57f0ull);
}

}  // namespace
}  // namespace flyvo::reloc
