// Terrain and renderer: determinism, projection consistency with the depth maps, texture
// strength, photometric options.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <numeric>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "alloc_counter.h"
#include "flyvo/synth/synth.h"

namespace flyvo::synth {
namespace {

// A 20 m tile keeps generation fast; the scenarios' footprints simply wrap around it.
TerrainConfig smallTerrain(std::uint64_t seed = 1) {
  TerrainConfig c;
  c.seed = seed;
  c.size_log2 = 11;
  return c;
}

class SynthRender : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto t = Terrain::generate(smallTerrain());
    ASSERT_TRUE(t) << t.status().toString();
    terrain_ = std::move(*t).release();
  }
  static void TearDownTestSuite() {
    delete terrain_;
    terrain_ = nullptr;
  }
  void SetUp() override {
    auto r = Renderer::create(*terrain_, defaultCamera());
    ASSERT_TRUE(r) << r.status().toString();
    renderer_ = std::move(*r);
    image_.resize(752, 480);
    depth_.resize(752, 480);
  }
  static Terrain* terrain_;
  std::unique_ptr<Renderer> renderer_;
  Image8 image_;
  ImageT<float> depth_;
};
Terrain* SynthRender::terrain_ = nullptr;

double meanOf(const Image8& im) {
  const auto* p = im.data();
  const std::size_t n = static_cast<std::size_t>(im.width()) * im.height();
  return std::accumulate(p, p + n, 0.0) / static_cast<double>(n);
}

TEST(SynthTerrain, SameSeedSameBitsOtherSeedDiffers) {
  auto a = Terrain::generate(smallTerrain(7));
  auto b = Terrain::generate(smallTerrain(7));
  auto c = Terrain::generate(smallTerrain(8));
  ASSERT_TRUE(a && b && c);
  int same_ab = 0, same_ac = 0, n = 0;
  for (double y = 0.0; y < 20.0; y += 0.37) {
    for (double x = 0.0; x < 20.0; x += 0.41) {
      ++n;
      same_ab +=
          (*a)->heightAt(x, y) == (*b)->heightAt(x, y) && (*a)->radianceAt(x, y, 0.3f) == (*b)->radianceAt(x, y, 0.3f);
      same_ac += (*a)->heightAt(x, y) == (*c)->heightAt(x, y);
    }
  }
  EXPECT_EQ(same_ab, n);
  EXPECT_LT(same_ac, n / 10);
}

TEST(SynthTerrain, GenerationDoesNotDependOnThreadCount) {
  TerrainConfig one = smallTerrain(3), two = smallTerrain(3);
  one.size_log2 = two.size_log2 = 9;
  one.threads = 1;
  two.threads = 3;
  auto a = Terrain::generate(one);
  auto b = Terrain::generate(two);
  ASSERT_TRUE(a && b);
  for (double y = 0.0; y < 5.12; y += 0.013) {
    for (double x = 0.0; x < 5.12; x += 0.029) {
      ASSERT_EQ((*a)->heightAt(x, y), (*b)->heightAt(x, y)) << x << ", " << y;
      ASSERT_EQ((*a)->radianceAt(x, y, 0.0f), (*b)->radianceAt(x, y, 0.0f)) << x << ", " << y;
    }
  }
}

TEST(SynthTerrain, HasMetresOfReliefAndIsPeriodic) {
  TerrainConfig c;  // the default 41 m tile the CLI uses
  auto t = Terrain::generate(c);
  ASSERT_TRUE(t);
  EXPECT_GT((*t)->maxHeight() - (*t)->minHeight(), 1.5);
  EXPECT_LT((*t)->maxHeight() - (*t)->minHeight(), 10.0);
  const double p = (*t)->periodM();
  EXPECT_NEAR(p, 40.96, 1e-9);
  for (double x : {0.3, 7.77, 21.5}) {
    EXPECT_DOUBLE_EQ((*t)->heightAt(x, 1.0), (*t)->heightAt(x + p, 1.0 - p));
  }
  // The slope bound really bounds the surface: finite differences never exceed it.
  double worst = 0.0;
  for (double y = 0.0; y < 10.0; y += 0.0137) {
    for (double x = 0.0; x < 10.0; x += 0.0071) {
      const double g = std::abs((*t)->heightAt(x + 1e-4, y) - (*t)->heightAt(x, y)) / 1e-4;
      worst = std::max(worst, g / (*t)->localSlopeBound(x, y));
    }
  }
  EXPECT_LE(worst, 1.0);
}

TEST(SynthTerrain, RejectsBadConfigNamingTheField) {
  TerrainConfig c;
  c.size_log2 = 3;
  auto t = Terrain::generate(c);
  ASSERT_FALSE(t);
  EXPECT_NE(t.status().message().find("size_log2"), std::string::npos) << t.status().message();
  c = TerrainConfig{};
  c.texel_m = -1.0;
  EXPECT_NE(c.validate().message().find("texel_m"), std::string::npos);
}

TEST_F(SynthRender, TwoRendersAreByteIdenticalAndRowSplitsAgree) {
  const SE3 T_w_c = Scenario(ScenarioKind::kSurvey).T_w_c(3.3);
  FrameParams p;
  p.read_noise_dn = 2.0;
  p.shot_dn_per_e = 0.05;
  p.noise_key = 99;
  ASSERT_TRUE(renderer_->render(T_w_c, p, image_.view(), depth_.view()));
  auto other = Renderer::create(*terrain_, defaultCamera());
  ASSERT_TRUE(other);
  Image8 again(752, 480);
  ImageT<float> depth_again(752, 480);
  // As two threads would: two row bands rendered separately.
  ASSERT_TRUE((*other)->render(T_w_c, p, again.view(), depth_again.view(), 0, 200));
  ASSERT_TRUE((*other)->render(T_w_c, p, again.view(), depth_again.view(), 200, 480));
  EXPECT_TRUE(std::equal(image_.data(), image_.data() + 752 * 480, again.data()));
  EXPECT_TRUE(std::equal(depth_.data(), depth_.data() + 752 * 480, depth_again.data()));
}

TEST_F(SynthRender, RenderingAllocatesNothing) {
  const Scenario sc(ScenarioKind::kSurvey);
  SE3 poses[3] = {sc.T_w_c(1.0), sc.T_w_c(1.001), sc.T_w_c(1.002)};
  FrameParams p;
  p.read_noise_dn = 1.0;
  const testsupport::AllocWatch watch;
  ASSERT_TRUE(renderer_->render(poses[0], p, image_.view(), depth_.view()));
  ASSERT_TRUE(renderer_->renderBlurred(poses, 3, p, image_.view(), depth_.view()));
  EXPECT_EQ(watch.allocations(), 0u);
}

TEST_F(SynthRender, RejectsWrongImageSize) {
  Image8 small(100, 100);
  const Status s = renderer_->render(SE3(), {}, small.view());
  ASSERT_FALSE(s);
  EXPECT_NE(s.message().find("100x100"), std::string::npos) << s.message();
}

// A point seen in frame A (its depth) lands in frame B where B's depth map and the poses say,
// and looks the same there (brightness constancy).
TEST_F(SynthRender, DepthAndPosesAreConsistentBetweenFrames) {
  const Scenario sc(ScenarioKind::kAggressive);
  const CameraModel cam = defaultCamera();
  const SE3 T_w_a = sc.T_w_c(4.0), T_w_b = sc.T_w_c(4.25);
  Image8 img_b(752, 480);
  ImageT<float> depth_b(752, 480);
  ASSERT_TRUE(renderer_->render(T_w_a, {}, image_.view(), depth_.view()));
  ASSERT_TRUE(renderer_->render(T_w_b, {}, img_b.view(), depth_b.view()));
  const SE3 T_b_w = T_w_b.inverse();
  int tested = 0, depth_ok = 0, visible = 0;
  std::vector<double> photo_err;
  for (int y = 10; y < 470; y += 23) {
    for (int x = 10; x < 742; x += 29) {
      const float z_a = depth_.view().at(x, y);
      ASSERT_GT(z_a, 0.0f);
      Eigen::Vector3d bearing;
      ASSERT_TRUE(cam.unproject(Eigen::Vector2d(x, y), &bearing));
      const Eigen::Vector3d X_w = T_w_a * (bearing * (static_cast<double>(z_a) / bearing.z()));
      // The depth map agrees with an independent ray cast of the same pixel.
      Eigen::Vector3d hit;
      ASSERT_GT(renderer_->castPixel(T_w_a, x, y, &hit), 0.0);
      ASSERT_LT((hit - X_w).norm(), 1e-4);
      ASSERT_NEAR(X_w.z(), terrain_->heightAt(X_w.x(), X_w.y()), 2e-4);
      const Eigen::Vector3d X_b = T_b_w * X_w;
      Eigen::Vector2d uv;
      if (!cam.project(X_b, &uv) || !cam.isInFrame(uv, 2.0)) continue;
      ++tested;
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      const double z_map = depth_b.view().at(u, v);
      // Nearest-pixel lookup: allow for the surface slope over half a pixel.
      if (std::abs(z_map - X_b.z()) < 0.01 + 0.01 * X_b.z()) ++depth_ok;
      if (std::abs(z_map - X_b.z()) < 0.05 * X_b.z()) {
        ++visible;
        // Bilinear intensity in B at the projected position.
        const int u0 = static_cast<int>(std::floor(uv.x())), v0 = static_cast<int>(std::floor(uv.y()));
        const double ax = uv.x() - u0, ay = uv.y() - v0;
        const auto I = [&](int uu, int vv) { return static_cast<double>(img_b.view().at(uu, vv)); };
        const double ib = (1 - ay) * ((1 - ax) * I(u0, v0) + ax * I(u0 + 1, v0)) +
                          ay * ((1 - ax) * I(u0, v0 + 1) + ax * I(u0 + 1, v0 + 1));
        photo_err.push_back(std::abs(ib - image_.view().at(x, y)));
      }
    }
  }
  ASSERT_GT(tested, 150);
  EXPECT_GT(depth_ok, 0.95 * tested) << depth_ok << " of " << tested;
  ASSERT_GT(visible, 100);
  std::sort(photo_err.begin(), photo_err.end());
  // Resampling a textured image at sub-pixel offsets, and a different mip footprint in the
  // second view, leave a few grey levels; a wrong pose or depth gives tens.
  EXPECT_LT(photo_err[photo_err.size() / 2], 6.0);
}

TEST_F(SynthRender, TextureIsRichEnoughForVisualOdometry) {
  for (ScenarioKind k : {ScenarioKind::kSurvey, ScenarioKind::kOrbit, ScenarioKind::kHover}) {
    ASSERT_TRUE(renderer_->render(Scenario(k).T_w_c(5.0), {}, image_.view()));
    const cv::Mat m(480, 752, CV_8UC1, image_.data());
    cv::Scalar mean, stddev;
    cv::meanStdDev(m, mean, stddev);
    EXPECT_GT(mean[0], 50.0) << scenarioName(k);
    EXPECT_LT(mean[0], 200.0) << scenarioName(k);
    EXPECT_GT(stddev[0], 12.0) << scenarioName(k);
    // Gradient statistics: most pixels see some texture, not flat areas.
    int textured = 0;
    for (int y = 1; y < 479; ++y) {
      for (int x = 1; x < 751; ++x) {
        const int gx = m.at<std::uint8_t>(y, x + 1) - m.at<std::uint8_t>(y, x - 1);
        const int gy = m.at<std::uint8_t>(y + 1, x) - m.at<std::uint8_t>(y - 1, x);
        textured += std::abs(gx) + std::abs(gy) >= 4;
      }
    }
    EXPECT_GT(textured, 0.4 * 750 * 478) << scenarioName(k);
    std::vector<cv::KeyPoint> corners;
    cv::FAST(m, corners, 20, true);
    EXPECT_GT(corners.size(), 400u) << scenarioName(k);
    // Spread over the image, not clumped: each of a 4x3 grid of cells has corners.
    int cells[12] = {};
    for (const auto& kp : corners)
      ++cells[std::min(3, static_cast<int>(kp.pt.x / 188)) + 4 * std::min(2, static_cast<int>(kp.pt.y / 160))];
    EXPECT_GT(*std::min_element(cells, cells + 12), 5) << scenarioName(k);
  }
}

TEST_F(SynthRender, GainScalesBrightness) {
  const SE3 T_w_c = Scenario(ScenarioKind::kHover).T_w_c(1.0);
  FrameParams p;
  ASSERT_TRUE(renderer_->render(T_w_c, p, image_.view()));
  const double base = meanOf(image_);
  p.gain = 0.6;
  ASSERT_TRUE(renderer_->render(T_w_c, p, image_.view()));
  EXPECT_NEAR(meanOf(image_) / base, 0.6, 0.01);
}

TEST_F(SynthRender, NoiseHasTheRequestedSigmaAndIsSeeded) {
  const SE3 T_w_c = Scenario(ScenarioKind::kSurvey).T_w_c(2.0);
  ASSERT_TRUE(renderer_->render(T_w_c, {}, image_.view()));
  const Image8 clean = image_;
  FrameParams p;
  p.read_noise_dn = 4.0;
  p.noise_key = 5;
  ASSERT_TRUE(renderer_->render(T_w_c, p, image_.view()));
  const Image8 noisy = image_;
  double sum = 0.0, sum2 = 0.0;
  const std::size_t n = 752 * 480;
  for (std::size_t i = 0; i < n; ++i) {
    const double d = static_cast<double>(noisy.data()[i]) - clean.data()[i];
    sum += d;
    sum2 += d * d;
  }
  const double mean = sum / n, sigma = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.05);
  // Quantisation adds 1/12 DN^2.
  EXPECT_NEAR(sigma, std::sqrt(16.0 + 1.0 / 12.0), 0.1);
  p.noise_key = 6;
  ASSERT_TRUE(renderer_->render(T_w_c, p, image_.view()));
  EXPECT_FALSE(std::equal(noisy.data(), noisy.data() + n, image_.data()));
  p.noise_key = 5;
  ASSERT_TRUE(renderer_->render(T_w_c, p, image_.view()));
  EXPECT_TRUE(std::equal(noisy.data(), noisy.data() + n, image_.data()));
}

double gradientEnergy(const Image8& im) {
  double e = 0.0;
  for (int y = 0; y < im.height(); ++y) {
    for (int x = 1; x < im.width(); ++x) {
      const double g = static_cast<double>(im.view().at(x, y)) - im.view().at(x - 1, y);
      e += g * g;
    }
  }
  return e;
}

TEST_F(SynthRender, MotionBlurAveragesSubFrames) {
  const Scenario sc(ScenarioKind::kAggressive);
  SE3 same[5], moving[5];
  for (int i = 0; i < 5; ++i) {
    same[i] = sc.T_w_c(3.0);
    moving[i] = sc.T_w_c(3.0 + 0.004 * i);  // 16 ms exposure during a fast yaw
  }
  ASSERT_TRUE(renderer_->render(same[0], {}, image_.view()));
  const Image8 sharp = image_;
  ASSERT_TRUE(renderer_->renderBlurred(same, 5, {}, image_.view()));
  int max_diff = 0;
  for (std::size_t i = 0; i < 752 * 480; ++i)
    max_diff = std::max(max_diff, std::abs(image_.data()[i] - sharp.data()[i]));
  EXPECT_LE(max_diff, 1);  // identical sub-frames: only float rounding of the average
  ASSERT_TRUE(renderer_->renderBlurred(moving, 5, {}, image_.view()));
  EXPECT_LT(gradientEnergy(image_), 0.8 * gradientEnergy(sharp));
  EXPECT_NEAR(meanOf(image_), meanOf(sharp), 3.0);
  EXPECT_FALSE(renderer_->renderBlurred(moving, 0, {}, image_.view()));
}

// A sub-pixel's ray hits where the pixel rays around it say: between them on the surface.
TEST_F(SynthRender, CastRayAlongASubPixelBearingAgreesWithThePixelRays) {
  const SE3 T_w_c = Scenario(ScenarioKind::kSurvey).T_w_c(3.0);
  const CameraModel cam = defaultCamera();
  Eigen::Vector3d f, hit, hit_px;
  ASSERT_TRUE(cam.unproject(Eigen::Vector2d(300.0, 200.0), &f));
  EXPECT_NEAR(renderer_->castRay(T_w_c, 3.0 * f, &hit), renderer_->castPixel(T_w_c, 300, 200, &hit_px), 1e-5);
  EXPECT_LT((hit - hit_px).norm(), 1e-5);
  ASSERT_TRUE(cam.unproject(Eigen::Vector2d(300.5, 200.5), &f));
  const double t = renderer_->castRay(T_w_c, f, &hit);
  ASSERT_GT(t, 0.0);
  EXPECT_NEAR(hit.z(), terrain_->heightAt(hit.x(), hit.y()), 2e-4);
  EXPECT_LT(renderer_->castRay(T_w_c, Eigen::Vector3d::Zero()), 0.0);
}

// The flat terrain is the plane z = 0 with the relief's texture: every depth is the plane's,
// and the image is as textured as the relief's.
TEST(SynthFlatTerrain, IsThePlaneZeroWithTheReliefsTexture) {
  TerrainConfig c = smallTerrain(3);
  c.flat = true;
  auto flat = Terrain::generate(c);
  ASSERT_TRUE(flat) << flat.status().toString();
  EXPECT_EQ((*flat)->minHeight(), 0.0);
  EXPECT_EQ((*flat)->maxHeight(), 0.0);
  EXPECT_EQ((*flat)->heightAt(1.234, -5.678), 0.0);
  const CameraModel cam = defaultCamera();
  auto r = Renderer::create(**flat, cam);
  ASSERT_TRUE(r) << r.status().toString();
  const SE3 T_w_c = Scenario(ScenarioKind::kAggressive).T_w_c(2.0);
  Image8 image(752, 480);
  ImageT<float> depth(752, 480);
  ASSERT_TRUE((*r)->render(T_w_c, {}, image.view(), depth.view()));
  const Eigen::Vector3d& o = T_w_c.translation();
  for (int y = 5; y < 480; y += 47) {
    for (int x = 5; x < 752; x += 61) {
      Eigen::Vector3d b;
      ASSERT_TRUE(cam.unproject(Eigen::Vector2d(x, y), &b));
      const Eigen::Vector3d d_w = T_w_c.unitQuaternion() * b;
      ASSERT_LT(d_w.z(), 0.0);
      const double z_plane = -o.z() / d_w.z() * b.z();
      EXPECT_NEAR(depth.view().at(x, y), z_plane, 2e-6 * z_plane) << x << " " << y;
    }
  }
  // Texture: the grey-level spread of the relief's image, within a factor of two.
  auto relief = Terrain::generate(smallTerrain(3));
  ASSERT_TRUE(relief);
  auto rr = Renderer::create(**relief, cam);
  ASSERT_TRUE(rr);
  Image8 relief_image(752, 480);
  ASSERT_TRUE((*rr)->render(T_w_c, {}, relief_image.view()));
  const auto spread = [](const Image8& im) {
    cv::Mat m(im.height(), im.width(), CV_8UC1, const_cast<std::uint8_t*>(im.data()));
    cv::Scalar mean, sd;
    cv::meanStdDev(m, mean, sd);
    return sd[0];
  };
  EXPECT_GT(spread(image), 0.5 * spread(relief_image));
  EXPECT_LT(spread(image), 2.0 * spread(relief_image));
}

}  // namespace
}  // namespace flyvo::synth
