// SIMD kernels (SSE2 on x86-64, NEON on aarch64) against their scalar references, on random
// images and on a real camera frame: integer kernels exactly, float kernels within a
// tolerance stated per test. Runs on the host and under qemu-aarch64.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "data.h"
#include "dataset_cameras.h"
#include "flyvo/vision/fast.h"
#include "flyvo/vision/kernels.h"
#include "flyvo/vision/undistort.h"

namespace flyvo::vision {
namespace {

namespace fs = std::filesystem;
using testsupport::dataDir;

struct TestImage {
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride = 0;
  std::vector<std::uint8_t> pixels;
  const std::uint8_t* at(int x, int y) const { return pixels.data() + y * stride + x; }
};

// The stride is wider than the image so a kernel that ignores it reads the wrong pixels.
TestImage randomImage(int width, int height, std::uint32_t seed) {
  TestImage img{width, height, width + 13, {}};
  img.pixels.resize(static_cast<std::size_t>(img.stride) * static_cast<std::size_t>(height));
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> d(0, 255);
  for (std::uint8_t& p : img.pixels) p = static_cast<std::uint8_t>(d(rng));
  return img;
}

// Frame 000000 of the shared KITTI excerpt: 1226 x 370, an odd-ish width that exercises the
// scalar tails of every row.
TestImage realImage() {
  const fs::path png = dataDir() / "kitti_odometry_07_first160" / "image_0" / "000000.png";
  const cv::Mat m = cv::imread(png.string(), cv::IMREAD_GRAYSCALE);
  TestImage img;
  if (m.empty()) return img;
  img.width = m.cols;
  img.height = m.rows;
  img.stride = m.cols;
  img.pixels.assign(m.data, m.data + m.total());
  return img;
}

void expectHalfSampleAgrees(const TestImage& src, const std::string& what) {
  const int w = src.width / 2;
  const int h = src.height / 2;
  const std::ptrdiff_t dst_stride = w + 5;
  std::vector<std::uint8_t> ref(static_cast<std::size_t>(dst_stride * h), 0);
  std::vector<std::uint8_t> simd(ref.size(), 0);
  scalar::halfSample(src.pixels.data(), src.stride, ref.data(), dst_stride, w, h);
  halfSample(src.pixels.data(), src.stride, simd.data(), dst_stride, w, h);
  int mismatches = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const auto i = static_cast<std::size_t>(y * dst_stride + x);
      mismatches += ref[i] != simd[i] ? 1 : 0;
    }
  }
  EXPECT_EQ(mismatches, 0) << what << " (" << simdPathName() << ")";
  // The reference itself: a 2x2 block mean with rounding half up.
  const std::uint8_t* s = src.at(2 * (w - 1), 2 * (h - 1));
  const int sum = s[0] + s[1] + s[src.stride] + s[src.stride + 1];
  EXPECT_EQ(ref[static_cast<std::size_t>((h - 1) * dst_stride + w - 1)], (sum + 2) / 4) << what;
}

// The agreement tests below prove nothing if the SIMD entry points quietly fell back to the
// scalar code: check that the expected path was compiled in.
TEST(SimdKernels, CompiledPathMatchesTheTarget) {
#if defined(__aarch64__)
  EXPECT_STREQ(simdPathName(), "neon");
#elif defined(__x86_64__)
  EXPECT_STREQ(simdPathName(), "sse2");
#else
  GTEST_SKIP() << "no SIMD path for this target; kernels run the scalar code (" << simdPathName() << ")";
#endif
}

TEST(SimdKernels, HalfSampleMatchesScalarExactlyOnRandomImages) {
  const int sizes[][2] = {{752, 480}, {376, 240}, {47, 30}, {33, 17}, {16, 2}, {2, 2}, {1226, 370}};
  std::uint32_t seed = 1;
  for (const auto& s : sizes) {
    expectHalfSampleAgrees(randomImage(s[0], s[1], seed++), std::to_string(s[0]) + "x" + std::to_string(s[1]));
  }
}

TEST(SimdKernels, HalfSampleMatchesScalarExactlyOnRealImage) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const TestImage img = realImage();
  ASSERT_FALSE(img.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectHalfSampleAgrees(img, "kitti 000000");
}

TEST(SimdKernels, HalfSampleSaturatedImageStaysSaturated) {
  TestImage img = randomImage(64, 8, 3);
  std::fill(img.pixels.begin(), img.pixels.end(), std::uint8_t{255});
  std::vector<std::uint8_t> out(32 * 4, 0);
  halfSample(img.pixels.data(), img.stride, out.data(), 32, 32, 4);
  EXPECT_TRUE(std::all_of(out.begin(), out.end(), [](std::uint8_t v) { return v == 255; }));
}

void expectPatchSumsAgree(const TestImage& img, std::uint32_t seed, int n_positions, const std::string& what) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> px(0, img.width - 8), py(0, img.height - 8), grey(0, 255);
  for (int k = 0; k < n_positions; ++k) {
    std::uint8_t tmpl[64];
    for (std::uint8_t& t : tmpl) t = static_cast<std::uint8_t>(grey(rng));
    const std::uint8_t* p = img.at(px(rng), py(rng));
    const PatchSums8 a = scalar::patchSums8x8(p, img.stride, tmpl);
    const PatchSums8 b = patchSums8x8(p, img.stride, tmpl);
    ASSERT_EQ(a.sum, b.sum) << what << " position " << k;
    ASSERT_EQ(a.sumsq, b.sumsq) << what << " position " << k;
    ASSERT_EQ(a.cross, b.cross) << what << " position " << k;
  }
}

// FAST pretest: every row of the image (3-pixel margin), several thresholds, the SIMD blocks
// and the scalar tail both exercised by the widths.
void expectFastPretestAgrees(const TestImage& img, const std::string& what) {
  const int n = img.width - 6;
  std::vector<std::int32_t> ref(static_cast<std::size_t>(n)), simd(ref.size());
  for (const int threshold : {1, 20, 60, 254}) {
    for (int y = 3; y < img.height - 3; ++y) {
      const std::uint8_t* c = img.at(3, y);
      const int a = scalar::fastPretest(c, img.stride, n, threshold, ref.data());
      const int b = fastPretest(c, img.stride, n, threshold, simd.data());
      ASSERT_EQ(a, b) << what << " row " << y << " threshold " << threshold;
      for (int k = 0; k < a; ++k)
        ASSERT_EQ(ref[static_cast<std::size_t>(k)], simd[static_cast<std::size_t>(k)]) << what;
    }
  }
}

TEST(SimdKernels, FastPretestMatchesScalarExactly) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const int sizes[][2] = {{752, 40}, {47, 30}, {22, 9}, {7, 7}};
  std::uint32_t seed = 21;
  for (const auto& s : sizes) {
    expectFastPretestAgrees(randomImage(s[0], s[1], seed++), std::to_string(s[0]) + "x" + std::to_string(s[1]));
  }
  const TestImage img = realImage();
  ASSERT_FALSE(img.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectFastPretestAgrees(img, "kitti 000000");
}

// The pretest may only drop pixels that are not corners: on a real frame, every FAST-9
// corner passes it, and it drops most other pixels (else it would save nothing).
TEST(SimdKernels, FastPretestKeepsEveryCornerAndDropsMostPixels) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const TestImage img = realImage();
  ASSERT_FALSE(img.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  const ImageView8 view{img.pixels.data(), img.width, img.height, img.stride};
  const int n = img.width - 6;
  std::vector<std::int32_t> pass(static_cast<std::size_t>(n));
  long corners = 0, passed = 0, pixels = 0;
  for (int y = 3; y < img.height - 3; ++y) {
    const int m = fastPretest(img.at(3, y), img.stride, n, 20, pass.data());
    std::vector<bool> ok(static_cast<std::size_t>(n), false);
    for (int k = 0; k < m; ++k) ok[static_cast<std::size_t>(pass[static_cast<std::size_t>(k)])] = true;
    for (int x = 3; x < img.width - 3; ++x) {
      if (isFast9Corner(view, x, y, 20)) {
        ++corners;
        ASSERT_TRUE(ok[static_cast<std::size_t>(x - 3)]) << "corner at " << x << "," << y << " failed the pretest";
      }
    }
    passed += m;
    pixels += n;
  }
  EXPECT_GT(corners, 1000);
  EXPECT_LT(passed, pixels / 4) << "the pretest kept " << passed << " of " << pixels << " pixels";
}

// FAST-9 by its definition, written for reading rather than speed: some start on the circle
// from which 9 pixels in a row (wrapping) are all brighter, or all darker.
bool referenceFast9(const std::uint8_t* c, std::ptrdiff_t stride, int threshold) {
  static constexpr int kX[16] = {0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1};
  static constexpr int kY[16] = {-3, -3, -2, -1, 0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3};
  for (const int sign : {1, -1}) {
    for (int start = 0; start < 16; ++start) {
      int run = 0;
      while (run < 9) {
        const int i = (start + run) % 16;
        const int d = c[kY[i] * stride + kX[i]] - c[0];
        if (!(sign * d > threshold)) break;
        ++run;
      }
      if (run == 9) return true;
    }
  }
  return false;
}

// Every pixel with the margin the SIMD test needs (3, and 4 on the right), several thresholds:
// the scalar test and the SIMD test against the reference. Counts the corners in *corners.
void expectFast9Agrees(const TestImage& img, const std::vector<int>& thresholds, const std::string& what,
                       long* corners) {
  *corners = 0;
  for (const int threshold : thresholds) {
    for (int y = 3; y < img.height - 3; ++y) {
      for (int x = 3; x < img.width - 4; ++x) {
        const std::uint8_t* c = img.at(x, y);
        const bool ref = referenceFast9(c, img.stride, threshold);
        ASSERT_EQ(scalar::fast9SegmentTest(c, img.stride, threshold), ref)
            << what << " scalar at " << x << "," << y << " threshold " << threshold;
        ASSERT_EQ(fast9SegmentTest(c, img.stride, threshold), ref)
            << what << " " << simdPathName() << " at " << x << "," << y << " threshold " << threshold;
        *corners += ref ? 1 : 0;
      }
    }
  }
}

// Pixels drawn from {128 +- 20 +- {0, 1}, 128}: with threshold 20 most circle pixels sit at or
// next to a bound, so the strict comparisons and the arcs of exactly 8, 9 and 16 all occur.
TestImage boundaryImage(int width, int height, std::uint32_t seed) {
  TestImage img = randomImage(width, height, seed);
  const std::uint8_t levels[] = {107, 108, 109, 128, 147, 148, 149};
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> pick(0, 6);
  for (std::uint8_t& p : img.pixels) p = levels[pick(rng)];
  for (int y = 0; y < height; y += 2) {  // a centre of 128 on every other row
    for (int x = 0; x < width; x += 2) img.pixels[static_cast<std::size_t>(y * img.stride + x)] = 128;
  }
  return img;
}

TEST(SimdKernels, Fast9SegmentTestMatchesTheDefinitionOnEveryPixel) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  // Uniform noise: corners are rare but exist at low thresholds; a negative threshold takes
  // the scalar fallback, 255 and above admit nothing.
  long corners = 0;
  expectFast9Agrees(randomImage(97, 61, 41), {-3, 0, 1, 5, 20, 60, 254, 255, 300}, "random", &corners);
  EXPECT_GT(corners, 100);
  // Few grey levels around the bounds, and blocky images with long arcs.
  expectFast9Agrees(boundaryImage(120, 80, 42), {19, 20, 21}, "boundary", &corners);
  EXPECT_GT(corners, 200);
  TestImage blocks = randomImage(160, 120, 43);
  std::mt19937 rng(44);
  std::uniform_int_distribution<int> grey(0, 255);
  for (int by = 0; by < 120; by += 6) {
    for (int bx = 0; bx < 160; bx += 5) {
      const auto g = static_cast<std::uint8_t>(grey(rng));
      for (int y = by; y < std::min(by + 6, 120); ++y)
        for (int x = bx; x < std::min(bx + 5, 160); ++x)
          blocks.pixels[static_cast<std::size_t>(y * blocks.stride + x)] = g;
    }
  }
  expectFast9Agrees(blocks, {1, 20, 60}, "blocks", &corners);
  EXPECT_GT(corners, 1000);
  const TestImage img = realImage();
  ASSERT_FALSE(img.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectFast9Agrees(img, {10, 20, 40}, "kitti 000000", &corners);
  EXPECT_GT(corners, 1000);
}

void expectGradientSumsAgree(const TestImage& img, std::uint32_t seed, int n_positions, const std::string& what) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> px(1, img.width - 9), py(1, img.height - 9);
  for (int k = 0; k < n_positions; ++k) {
    const std::uint8_t* p = img.at(px(rng), py(rng));
    const GradientSums8 a = scalar::gradientSums8x8(p, img.stride);
    const GradientSums8 b = gradientSums8x8(p, img.stride);
    ASSERT_EQ(a.xx, b.xx) << what << " position " << k;
    ASSERT_EQ(a.xy, b.xy) << what << " position " << k;
    ASSERT_EQ(a.yy, b.yy) << what << " position " << k;
  }
}

TEST(SimdKernels, GradientSumsMatchScalarExactly) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  expectGradientSumsAgree(randomImage(100, 60, 9), 5, 500, "random");
  const TestImage img = realImage();
  ASSERT_FALSE(img.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectGradientSumsAgree(img, 6, 2000, "kitti 000000");
  // Extreme gradients: a 0/255 checkerboard gives |d| = 255 everywhere it changes.
  TestImage cb = randomImage(16, 16, 1);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) cb.pixels[static_cast<std::size_t>(y * cb.stride + x)] = ((x / 2 + y) & 1) ? 255 : 0;
  expectGradientSumsAgree(cb, 7, 50, "checkerboard");
}

TEST(SimdKernels, PatchSumsMatchScalarExactly) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  expectPatchSumsAgree(randomImage(100, 60, 7), 11, 500, "random");
  const TestImage real = realImage();
  ASSERT_FALSE(real.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectPatchSumsAgree(real, 12, 500, "kitti 000000");
}

TEST(SimdKernels, PatchSumsOfWhitePatchAreTheLargestValues) {
  std::vector<std::uint8_t> white(8 * 8, 255);
  const PatchSums8 s = patchSums8x8(white.data(), 8, white.data());
  EXPECT_EQ(s.sum, 64 * 255);
  EXPECT_EQ(s.sumsq, 64 * 255 * 255);
  EXPECT_EQ(s.cross, 64 * 255 * 255);
}

// Relative tolerance for float kernels: the SIMD sample is the same expression per pixel (so
// exact on x86 without FMA; within a few ulp where the compiler fuses multiply-adds), and the
// moments are sums of 64 terms in a different order, each term below 255^2.
constexpr float kSampleTol = 1e-4f;     // grey levels, absolute
constexpr float kMomentRelTol = 1e-5f;  // relative to the sum of |terms|

void expectSamplingAgrees(const TestImage& img, std::uint32_t seed, const std::string& what) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> frac(0.0f, 1.0f);
  const int shapes[][2] = {{4, 4}, {6, 6}, {8, 8}, {10, 10}, {5, 3}};
  for (const auto& s : shapes) {
    std::uniform_int_distribution<int> px(0, img.width - s[0] - 1), py(0, img.height - s[1] - 1);
    for (int k = 0; k < 200; ++k) {
      const BilinearWeights w = BilinearWeights::of(frac(rng), frac(rng));
      const std::uint8_t* p = img.at(px(rng), py(rng));
      float a[100], b[100];
      scalar::sampleBilinear(p, img.stride, w, s[0], s[1], a);
      sampleBilinear(p, img.stride, w, s[0], s[1], b);
      for (int i = 0; i < s[0] * s[1]; ++i) {
        ASSERT_NEAR(a[i], b[i], kSampleTol) << what << " " << s[0] << "x" << s[1] << " sample " << i;
      }
    }
  }
}

TEST(SimdKernels, BilinearSamplingMatchesScalar) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  expectSamplingAgrees(randomImage(90, 70, 21), 22, "random");
  const TestImage real = realImage();
  ASSERT_FALSE(real.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectSamplingAgrees(real, 23, "kitti 000000");
}

TEST(SimdKernels, BilinearSamplingAtIntegerOffsetIsThePixel) {
  const TestImage img = randomImage(20, 20, 5);
  float out[16];
  sampleBilinear(img.at(3, 4), img.stride, BilinearWeights::of(0.0f, 0.0f), 4, 4, out);
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) EXPECT_EQ(out[r * 4 + c], static_cast<float>(img.at(3 + c, 4 + r)[0]));
  }
}

void expectMomentsAgree(const TestImage& img, std::uint32_t seed, const std::string& what) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> frac(0.0f, 1.0f), grad(-60.0f, 60.0f), grey(0.0f, 255.0f);
  for (const int n : {4, 8, 6}) {  // 6 takes the scalar path inside the SIMD entry point
    std::uniform_int_distribution<int> px(0, img.width - n - 1), py(0, img.height - n - 1);
    for (int k = 0; k < 200; ++k) {
      float tmpl[64], gx[64], gy[64];
      for (int i = 0; i < n * n; ++i) {
        tmpl[i] = grey(rng);
        gx[i] = grad(rng);
        gy[i] = grad(rng);
      }
      const float gain = 0.8f + 0.4f * frac(rng);
      const float bias = -20.0f + 40.0f * frac(rng);
      const BilinearWeights w = BilinearWeights::of(frac(rng), frac(rng));
      const std::uint8_t* p = img.at(px(rng), py(rng));
      const AlignMoments a = scalar::alignMoments(p, img.stride, w, n, tmpl, gx, gy, gain, bias);
      const AlignMoments b = alignMoments(p, img.stride, w, n, tmpl, gx, gy, gain, bias);
      // Scale of each sum: n^2 terms of at most |r| * |other| with |r| < 2 * 255.
      const float area = static_cast<float>(n * n);
      const float scale_e2 = area * 510.0f * 510.0f, scale_g = area * 510.0f * 60.0f, scale_t = area * 510.0f * 255.0f,
                  scale_1 = area * 510.0f;
      const std::string at = what + " n=" + std::to_string(n) + " patch " + std::to_string(k);
      ASSERT_NEAR(a.e2, b.e2, kMomentRelTol * scale_e2) << at;
      ASSERT_NEAR(a.gx, b.gx, kMomentRelTol * scale_g) << at;
      ASSERT_NEAR(a.gy, b.gy, kMomentRelTol * scale_g) << at;
      ASSERT_NEAR(a.t, b.t, kMomentRelTol * scale_t) << at;
      ASSERT_NEAR(a.one, b.one, kMomentRelTol * scale_1) << at;
    }
  }
}

TEST(SimdKernels, AlignMomentsMatchScalar) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  expectMomentsAgree(randomImage(80, 64, 31), 32, "random");
  const TestImage real = realImage();
  ASSERT_FALSE(real.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectMomentsAgree(real, 33, "kitti 000000");
}

TEST(SimdKernels, AlignMomentsOfAPerfectMatchAreZero) {
  const TestImage img = randomImage(20, 20, 9);
  float tmpl[64], gx[64], gy[64];
  for (int r = 0; r < 8; ++r) {
    for (int c = 0; c < 8; ++c) {
      tmpl[r * 8 + c] = static_cast<float>(img.at(2 + c, 2 + r)[0]);
      gx[r * 8 + c] = 1.0f;
      gy[r * 8 + c] = -1.0f;
    }
  }
  const AlignMoments m =
      alignMoments(img.at(2, 2), img.stride, BilinearWeights::of(0.0f, 0.0f), 8, tmpl, gx, gy, 1.0f, 0.0f);
  EXPECT_EQ(m.e2, 0.0f);
  EXPECT_EQ(m.one, 0.0f);
  // A uniform bias of 3 gives r = -3 everywhere.
  const AlignMoments b =
      alignMoments(img.at(2, 2), img.stride, BilinearWeights::of(0.0f, 0.0f), 8, tmpl, gx, gy, 1.0f, 3.0f);
  EXPECT_FLOAT_EQ(b.e2, 64.0f * 9.0f);
  EXPECT_FLOAT_EQ(b.one, -64.0f * 3.0f);
  EXPECT_FLOAT_EQ(b.gx, -64.0f * 3.0f);
}

void expectMoments1DAgree(const TestImage& img, std::uint32_t seed, const std::string& what) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> frac(0.0f, 1.0f), grad(-60.0f, 60.0f), grey(0.0f, 255.0f);
  std::uniform_int_distribution<int> px(0, img.width - 9), py(0, img.height - 9);
  for (int k = 0; k < 200; ++k) {
    float tmpl[64], g[64];
    for (int i = 0; i < 64; ++i) {
      tmpl[i] = grey(rng);
      g[i] = grad(rng);
    }
    const float bias = -20.0f + 40.0f * frac(rng);
    const float fx = frac(rng), fy = frac(rng);
    const std::uint8_t* p = img.at(px(rng), py(rng));
    const AlignMoments1D a = scalar::alignMoments1D8x8(p, img.stride, fx, fy, tmpl, g, bias);
    const AlignMoments1D b = alignMoments1D8x8(p, img.stride, fx, fy, tmpl, g, bias);
    const std::string at = what + " patch " + std::to_string(k);
    ASSERT_NEAR(a.g, b.g, kMomentRelTol * 64.0f * 510.0f * 60.0f) << at;
    ASSERT_NEAR(a.one, b.one, kMomentRelTol * 64.0f * 510.0f) << at;
  }
}

// Block sums: SIMD against scalar (plain sums exactly), and the blend of the four windows at
// a fraction against the 1-D moments computed there directly, the use the depth filter makes
// of them: sum (I - T - b) g = blend(weighted) - sum T g - b sum g, sum (I - T - b) likewise.
void expectBlockSumsAgree(const TestImage& img, std::uint32_t seed, const std::string& what) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> frac(0.0f, 1.0f), grad(-60.0f, 60.0f), grey(0.0f, 255.0f);
  std::uniform_int_distribution<int> px(0, img.width - 9), py(0, img.height - 9);
  for (int k = 0; k < 200; ++k) {
    float tmpl[64], g[64];
    double sum_tg = 0.0, sum_t = 0.0, sum_g = 0.0;
    for (int i = 0; i < 64; ++i) {
      tmpl[i] = grey(rng);
      g[i] = grad(rng);
      sum_tg += static_cast<double>(tmpl[i]) * static_cast<double>(g[i]);
      sum_t += static_cast<double>(tmpl[i]);
      sum_g += static_cast<double>(g[i]);
    }
    const std::uint8_t* p = img.at(px(rng), py(rng));
    const std::string at = what + " block " + std::to_string(k);
    const BlockSums8 a = scalar::blockSums8x8(p, img.stride, g);
    const BlockSums8 b = blockSums8x8(p, img.stride, g);
    for (int w = 0; w < 4; ++w) {
      ASSERT_EQ(a.plain[w], b.plain[w]) << at << " window " << w;
      ASSERT_NEAR(a.weighted[w], b.weighted[w], kMomentRelTol * 64.0f * 255.0f * 60.0f) << at << " window " << w;
    }
    const float bias = -20.0f + 40.0f * frac(rng);
    const float fx = frac(rng), fy = frac(rng);
    const double dx = fx, dy = fy;
    const double wts[4] = {(1.0 - dx) * (1.0 - dy), dx * (1.0 - dy), (1.0 - dx) * dy, dx * dy};
    double blend_g = 0.0, blend_one = 0.0;
    for (int w = 0; w < 4; ++w) {
      blend_g += wts[w] * static_cast<double>(b.weighted[w]);
      blend_one += wts[w] * static_cast<double>(b.plain[w]);
    }
    const AlignMoments1D m = scalar::alignMoments1D8x8(p, img.stride, fx, fy, tmpl, g, bias);
    const double b_d = bias;
    ASSERT_NEAR(blend_g - sum_tg - b_d * sum_g, static_cast<double>(m.g), 1e-5 * 64.0 * 510.0 * 60.0) << at;
    ASSERT_NEAR(blend_one - sum_t - b_d * 64.0, static_cast<double>(m.one), 1e-5 * 64.0 * 510.0) << at;
  }
}

TEST(SimdKernels, BlockSumsMatchScalarAndGiveTheMomentsAtAnyFraction) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  expectBlockSumsAgree(randomImage(40, 30, 51), 52, "random");
  const TestImage img = realImage();
  ASSERT_FALSE(img.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectBlockSumsAgree(img, 53, "kitti 000000");
  // The plain sums are the window sums: a constant block of 7 gives 64 * 7 in every window.
  std::vector<std::uint8_t> flat(9 * 9, 7);
  float ones[64];
  std::fill(ones, ones + 64, 1.0f);
  const BlockSums8 c = blockSums8x8(flat.data(), 9, ones);
  for (int w = 0; w < 4; ++w) {
    EXPECT_EQ(c.plain[w], 448.0f);
    EXPECT_EQ(c.weighted[w], 448.0f);
  }
}

TEST(SimdKernels, AlignMoments1DMatchScalar) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  expectMoments1DAgree(randomImage(80, 64, 41), 42, "random");
  const TestImage real = realImage();
  ASSERT_FALSE(real.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectMoments1DAgree(real, 43, "kitti 000000");
}

// The 1-D moments are the 2-D ones with gain 1 and grad in the gx slot: the same bilinear
// samples, interpolated in another order.
TEST(SimdKernels, AlignMoments1DAreTheMomentsAlongOneGradient) {
  const TestImage img = randomImage(40, 40, 44);
  std::mt19937 rng(45);
  std::uniform_real_distribution<float> frac(0.0f, 1.0f), grad(-60.0f, 60.0f), grey(0.0f, 255.0f);
  for (int k = 0; k < 50; ++k) {
    float tmpl[64], g[64];
    for (int i = 0; i < 64; ++i) {
      tmpl[i] = grey(rng);
      g[i] = grad(rng);
    }
    const float fx = frac(rng), fy = frac(rng), bias = 10.0f * frac(rng);
    const std::uint8_t* p = img.at(3 + k % 20, 5 + k % 17);
    const AlignMoments1D a = scalar::alignMoments1D8x8(p, img.stride, fx, fy, tmpl, g, bias);
    const AlignMoments b = scalar::alignMoments(p, img.stride, BilinearWeights::of(fx, fy), 8, tmpl, g, g, 1.0f, bias);
    EXPECT_NEAR(a.g, b.gx, kMomentRelTol * 64.0f * 510.0f * 60.0f) << k;
    EXPECT_NEAR(a.one, b.one, kMomentRelTol * 64.0f * 510.0f) << k;
  }
  // An integer position with no bias matches its own pixels exactly.
  float tmpl[64], g[64];
  for (int r = 0; r < 8; ++r) {
    for (int c = 0; c < 8; ++c) {
      tmpl[r * 8 + c] = static_cast<float>(img.at(2 + c, 2 + r)[0]);
      g[r * 8 + c] = 1.0f;
    }
  }
  const AlignMoments1D m = alignMoments1D8x8(img.at(2, 2), img.stride, 0.0f, 0.0f, tmpl, g, 0.0f);
  EXPECT_EQ(m.g, 0.0f);
  EXPECT_EQ(m.one, 0.0f);
  const AlignMoments1D biased = alignMoments1D8x8(img.at(2, 2), img.stride, 0.0f, 0.0f, tmpl, g, 3.0f);
  EXPECT_FLOAT_EQ(biased.one, -64.0f * 3.0f);
  EXPECT_FLOAT_EQ(biased.g, -64.0f * 3.0f);
}

TEST(SimdKernels, DirectionalGradientMatchesScalar) {
  std::mt19937 rng(46);
  std::uniform_real_distribution<float> grad(-255.0f, 255.0f), angle(0.0f, 6.2831853f);
  for (const int n : {64, 16, 6}) {  // 6 takes the scalar path inside the SIMD entry point
    for (int k = 0; k < 100; ++k) {
      float gx[64], gy[64], ga[64], gb[64];
      for (int i = 0; i < n; ++i) {
        gx[i] = grad(rng);
        gy[i] = grad(rng);
      }
      const float th = angle(rng);
      const DirectionalGradient a = scalar::directionalGradient(gx, gy, n, std::cos(th), std::sin(th), ga);
      const DirectionalGradient b = directionalGradient(gx, gy, n, std::cos(th), std::sin(th), gb);
      for (int i = 0; i < n; ++i) ASSERT_NEAR(ga[i], gb[i], 1e-5f * 512.0f) << n << " " << k << " " << i;
      ASSERT_NEAR(a.gg, b.gg, kMomentRelTol * static_cast<float>(n) * 512.0f * 512.0f) << n << " " << k;
      ASSERT_NEAR(a.g, b.g, kMomentRelTol * static_cast<float>(n) * 512.0f) << n << " " << k;
    }
  }
  // Along x the projection is gx itself.
  float gx[8] = {1, -2, 3, -4, 5, -6, 7, -8}, gy[8] = {9, 9, 9, 9, 9, 9, 9, 9}, g[8];
  const DirectionalGradient s = directionalGradient(gx, gy, 8, 1.0f, 0.0f, g);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(g[i], gx[i]);
  EXPECT_EQ(s.g, -4.0f);
  EXPECT_EQ(s.gg, 204.0f);
}

void expectWarpAgrees(const TestImage& img, std::uint32_t seed, const std::string& what) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  for (const int size : {10, 8, 4, 7}) {
    for (int k = 0; k < 300; ++k) {
      // A rotation and scale up to 1.6x, so the grid spans at most ~1.6 * sqrt(2) * size.
      const float a = 0.8f + 0.8f * (0.5f + 0.5f * unit(rng));
      const float th = 3.14159f * unit(rng);
      AffineGrid g;
      g.du_x = a * std::cos(th);
      g.du_y = a * std::sin(th);
      g.dv_x = -a * std::sin(th) + 0.1f * unit(rng);
      g.dv_y = a * std::cos(th);
      const float margin = 2.5f * static_cast<float>(size) + 2.0f;
      std::uniform_real_distribution<float> ux(margin, static_cast<float>(img.width) - margin),
          vy(margin, static_cast<float>(img.height) - margin);
      g.u0 = ux(rng);
      g.v0 = vy(rng);
      float a_out[100], b_out[100];
      scalar::warpBilinear(img.pixels.data(), img.stride, g, size, a_out);
      warpBilinear(img.pixels.data(), img.stride, g, size, b_out);
      for (int i = 0; i < size * size; ++i) {
        ASSERT_NEAR(a_out[i], b_out[i], kSampleTol) << what << " size " << size << " grid " << k << " sample " << i;
      }
    }
  }
}

TEST(SimdKernels, AffineWarpMatchesScalar) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  expectWarpAgrees(randomImage(120, 90, 41), 42, "random");
  const TestImage real = realImage();
  ASSERT_FALSE(real.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectWarpAgrees(real, 43, "kitti 000000");
}

TEST(SimdKernels, AffineWarpWithIdentityGridCopiesPixels) {
  const TestImage img = randomImage(30, 30, 44);
  AffineGrid g;
  g.u0 = 5.0f;
  g.v0 = 7.0f;
  float out[64];
  warpBilinear(img.pixels.data(), img.stride, g, 8, out);
  for (int r = 0; r < 8; ++r) {
    for (int c = 0; c < 8; ++c) EXPECT_EQ(out[r * 8 + c], static_cast<float>(img.at(5 + c, 7 + r)[0]));
  }
  // Half a pixel right: the mean of horizontal neighbours.
  g.u0 = 5.5f;
  warpBilinear(img.pixels.data(), img.stride, g, 8, out);
  EXPECT_FLOAT_EQ(out[0], 0.5f * (static_cast<float>(img.at(5, 7)[0]) + static_cast<float>(img.at(6, 7)[0])));
}

// Random taps over the whole image, fractions including both ends (0 and 1024).
struct RemapTaps {
  std::vector<std::int16_t> xy;
  std::vector<std::uint16_t> fx, fy;
};
RemapTaps randomTaps(const TestImage& img, int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> x(0, img.width - 2), y(0, img.height - 2), f(0, kRemapOne);
  RemapTaps t;
  for (int i = 0; i < n; ++i) {
    t.xy.push_back(static_cast<std::int16_t>(x(rng)));
    t.xy.push_back(static_cast<std::int16_t>(y(rng)));
    const int k = i % 5;  // every fifth tap sits on an end of the fraction range
    t.fx.push_back(static_cast<std::uint16_t>(k == 0 ? 0 : k == 1 ? kRemapOne : f(rng)));
    t.fy.push_back(static_cast<std::uint16_t>(k == 2 ? kRemapOne : k == 3 ? 0 : f(rng)));
  }
  return t;
}

void expectRemapAgrees(const TestImage& img, std::uint32_t seed, const std::string& what) {
  for (const int n : {1, 7, 8, 9, 15, 16, 17, 752, 1226}) {
    const RemapTaps t = randomTaps(img, n, seed + static_cast<std::uint32_t>(n));
    std::vector<std::uint8_t> ref(static_cast<std::size_t>(n), 0), simd(static_cast<std::size_t>(n), 1);
    scalar::remapBilinear10(img.pixels.data(), img.stride, t.xy.data(), t.fx.data(), t.fy.data(), n, ref.data());
    remapBilinear10(img.pixels.data(), img.stride, t.xy.data(), t.fx.data(), t.fy.data(), n, simd.data());
    for (int i = 0; i < n; ++i) {
      ASSERT_EQ(ref[static_cast<std::size_t>(i)], simd[static_cast<std::size_t>(i)])
          << what << " n=" << n << " output " << i << " (" << simdPathName() << ")";
    }
  }
}

TEST(SimdKernels, RemapBilinearMatchesScalarExactly) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  expectRemapAgrees(randomImage(200, 100, 61), 62, "random");
  TestImage white = randomImage(64, 40, 63);
  std::fill(white.pixels.begin(), white.pixels.end(), std::uint8_t{255});
  expectRemapAgrees(white, 64, "white");  // the largest sums
  const TestImage real = realImage();
  ASSERT_FALSE(real.pixels.empty()) << "KITTI frame missing: set FLYVO_DATA_DIR";
  expectRemapAgrees(real, 65, "kitti 000000");
}

TEST(SimdKernels, RemapBilinearReferenceIsTheRoundedBilinearMean) {
  const TestImage img = randomImage(20, 20, 66);
  const std::uint8_t* p = img.at(4, 6);
  // Half way in both directions: the mean of the four taps, rounded half up.
  const std::int16_t xy[2] = {4, 6};
  const std::uint16_t half[1] = {kRemapOne / 2};
  std::uint8_t out = 0;
  scalar::remapBilinear10(img.pixels.data(), img.stride, xy, half, half, 1, &out);
  const int sum = p[0] + p[1] + p[img.stride] + p[img.stride + 1];
  EXPECT_EQ(out, (sum + 2) / 4);
  // Fraction 1024 in x is the right-hand pixel, exactly.
  const std::uint16_t one[1] = {kRemapOne}, zero[1] = {0};
  scalar::remapBilinear10(img.pixels.data(), img.stride, xy, one, zero, 1, &out);
  EXPECT_EQ(out, p[1]);
  scalar::remapBilinear10(img.pixels.data(), img.stride, xy, zero, one, 1, &out);
  EXPECT_EQ(out, p[img.stride]);
}

// The undistortion resampler runs integer bilinear with 10-bit weights: against the float
// interpolation of the same map, rounded, no pixel may differ by more than one grey level.
TEST(Undistorter, FixedPointResamplingMatchesFloatBilinearWithinOneGreyLevel) {
  const CameraModel cam =
      testsupport::makeCamera(160, 120, 120.0, 121.0, 79.5, 60.2, DistortionModel::kRadTan, {-0.28, 0.07, 2e-4, -1e-4});
  Undistorter und;
  ASSERT_TRUE(und.configure(cam));
  ASSERT_TRUE(und.active());
  const TestImage img = randomImage(cam.width, cam.height, 51);
  std::vector<std::uint8_t> out(static_cast<std::size_t>(cam.width * cam.height), 0);
  und.apply(ImageView8{img.pixels.data(), img.width, img.height, img.stride},
            MutableImageView8{out.data(), cam.width, cam.height, cam.width});
  int compared = 0, differing = 0, worst = 0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      Eigen::Vector2d src;
      if (!cam.project(Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0), &src) || src.x() < 0.0 ||
          src.y() < 0.0 || src.x() > cam.width - 1.0 || src.y() > cam.height - 1.0) {
        continue;
      }
      const auto su = static_cast<float>(src.x()), sv = static_cast<float>(src.y());
      const int x0 = std::min(static_cast<int>(su), cam.width - 2);
      const int y0 = std::min(static_cast<int>(sv), cam.height - 2);
      const float ax = su - static_cast<float>(x0), ay = sv - static_cast<float>(y0);
      const std::uint8_t* p = img.at(x0, y0);
      const float top = static_cast<float>(p[0]) + ax * static_cast<float>(p[1] - p[0]);
      const float bot = static_cast<float>(p[img.stride]) + ax * static_cast<float>(p[img.stride + 1] - p[img.stride]);
      const int expect = static_cast<int>(top + ay * (bot - top) + 0.5f);
      const int got = out[static_cast<std::size_t>(v * cam.width + u)];
      ++compared;
      differing += got != expect ? 1 : 0;
      worst = std::max(worst, std::abs(got - expect));
    }
  }
  EXPECT_GT(compared, cam.width * cam.height / 2);
  EXPECT_LE(worst, 1);
  // The weights' rounding (<= 0.25 grey) moves a result only when it lies near a half level.
  EXPECT_LT(differing, compared / 20) << differing << " of " << compared << " pixels differ";
}

}  // namespace
}  // namespace flyvo::vision
