#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "flyvo/vision/camera_f.h"
#include "flyvo/vision/fast.h"
#include "flyvo/vision/feature_align.h"
#include "flyvo/vision/patch.h"
#include "terrain_scene.h"

namespace flyvo::vision {
namespace {

// A continuous image function: the ground texture at 2.5 mm per pixel (rock edges a few
// pixels wide after 4x4 supersampling, so the sampled images are not aliased).
double texture(double u, double v) {
  return testsupport::TerrainScene::flat().radianceAt(0.0025 * u + 3.0, 0.0025 * v - 1.0);
}

// cur(y) = gain * texture(x0 + A_ref_cur (y - y0)) + bias, 4x4 supersampled.
Image8 renderWarped(int size, const Eigen::Matrix2d& A_ref_cur, const Eigen::Vector2d& x0, const Eigen::Vector2d& y0,
                    double gain, double bias) {
  Image8 img(size, size);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      double sum = 0.0;
      for (int s = 0; s < 16; ++s) {
        const Eigen::Vector2d yy(x - 0.375 + 0.25 * (s & 3), y - 0.375 + 0.25 * (s >> 2));
        const Eigen::Vector2d xx = x0 + A_ref_cur * (yy - y0);
        sum += texture(xx.x(), xx.y());
      }
      img.data()[y * size + x] = static_cast<std::uint8_t>(std::clamp(std::lround(gain * sum / 16.0 + bias), 0L, 255L));
    }
  }
  return img;
}

struct Case {
  Eigen::Matrix2d A_cur_ref;
  double gain;
  double bias;
  Eigen::Vector2d start_offset;
};

class FeatureAlignTest : public ::testing::TestWithParam<int> {};

TEST_P(FeatureAlignTest, RecoversSubPixelShiftUnderAffineWarpAndBrightnessChange) {
  const std::vector<Case> cases = {
      {Eigen::Matrix2d::Identity(), 1.0, 0.0, {0.7, -0.4}},
      {(Eigen::Matrix2d() << 1.1, 0.15, -0.1, 0.95).finished(), 1.15, -12.0, {1.2, -0.9}},
      {(Eigen::Matrix2d() << 0.8, -0.25, 0.2, 0.85).finished(), 0.85, 15.0, {-1.0, 1.4}},
  };
  const Case& c = cases[static_cast<std::size_t>(GetParam())];
  constexpr int kSize = 200;
  const Eigen::Matrix2d A_ref_cur = c.A_cur_ref.inverse();
  // Reference image: identity warp; features at its strongest corners.
  const Image8 ref = renderWarped(kSize, Eigen::Matrix2d::Identity(), {0, 0}, {0, 0}, 1.0, 0.0);
  ImagePyramid pyr;
  ASSERT_TRUE(pyr.configure(kSize, kSize, 1).isOk());
  ASSERT_TRUE(pyr.build(ref.view()).isOk());
  FastGridDetector det;
  FastGridConfig dc;
  dc.width = kSize;
  dc.height = kSize;
  dc.levels = 1;
  dc.cell_px = 20;
  dc.max_corners = 100;
  ASSERT_TRUE(det.configure(dc).isOk());
  std::vector<Corner> corners(100);
  const int n = det.detect(pyr, corners);
  int tested = 0;
  double max_err = 0.0;
  for (int i = 0; i < n && tested < 6; ++i) {
    const Eigen::Vector2d x0(double{corners[static_cast<std::size_t>(i)].u} + 0.37,
                             double{corners[static_cast<std::size_t>(i)].v} - 0.21);
    if (x0.x() < 40 || x0.y() < 40 || x0.x() > kSize - 40 || x0.y() > kSize - 40) continue;
    const Eigen::Vector2d y0(kSize / 2 + 0.43, kSize / 2 - 0.28);  // true position in cur
    const Image8 cur = renderWarped(kSize, A_ref_cur, x0, y0, c.gain, c.bias);
    float patch[100];
    ASSERT_TRUE(warpAffinePatch(ref.view(), A_ref_cur.cast<float>(), x0.cast<float>(), 10, patch));
    Eigen::Vector2f px = (y0 + c.start_offset).cast<float>();
    const Align2DResult r = align2D(cur.view(), patch, 8, Align2DConfig{}, &px);
    EXPECT_TRUE(r.converged) << "corner " << i;
    // Bilinear resampling of 8-bit images at different sub-pixel phases (the reference patch at
    // x0, the current image at y0) biases the optimum by a few hundredths of a pixel; with the
    // same phase and no warp the error is below 0.01 px. A tenth of a pixel is the claim.
    EXPECT_LT((px.cast<double>() - y0).norm(), 0.1) << "corner " << i << " ended at " << px.transpose();
    max_err = std::max(max_err, (px.cast<double>() - y0).norm());
    EXPECT_NEAR(double{r.gain}, c.gain, 0.05);
    ++tested;
  }
  EXPECT_GE(tested, 4);
  std::printf("case %d: %d features, max error %.3f px\n", GetParam(), tested, max_err);
}

INSTANTIATE_TEST_SUITE_P(Warps, FeatureAlignTest, ::testing::Values(0, 1, 2));

TEST(FeatureAlign, FailsOutsideTheImage) {
  Image8 img(50, 50);
  float patch[100] = {};
  for (int i = 0; i < 100; ++i) patch[i] = static_cast<float>(i % 10 * 10 + i / 10);
  Eigen::Vector2f px(2.0f, 25.0f);
  EXPECT_FALSE(align2D(std::as_const(img).view(), patch, 8, Align2DConfig{}, &px).converged);
}

// The reprojector warps each candidate's patch with the float warp through CameraF: it must
// agree with the double warp through CameraModel (whose derivation test_vision checks against
// finite differences) to float precision, over the whole raw image of a strong lens, and be
// the pinhole warp without one.
TEST(FeatureAlign, FloatAffineWarpAgreesWithTheDoubleOne) {
  const SE3 T_cur_ref(Eigen::Quaterniond(Eigen::AngleAxisd(0.15, Eigen::Vector3d(0.3, 1.0, -0.2).normalized())),
                      Eigen::Vector3d(0.12, -0.04, -0.25));
  CameraModel euroc = testsupport::testCamera();
  euroc.distortion = DistortionModel::kRadTan;
  euroc.d = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05};
  CameraModel uzh = euroc;
  uzh.d = {-0.40, 0.17, -4e-4, 6e-4};
  const CameraModel pin = testsupport::testCamera();
  int checked = 0;
  for (const CameraModel& cam : {euroc, uzh, pin}) {
    SCOPED_TRACE(distortionModelName(cam.distortion));
    const CameraF cam_f = CameraF::fromModel(cam);
    for (double u = 20.0; u < cam.width; u += 90.0) {
      for (double v = 20.0; v < cam.height; v += 70.0) {
        Eigen::Vector3d f;
        ASSERT_TRUE(cam.unproject(Eigen::Vector2d(u, v), &f));
        const Eigen::Vector3d p_ref = f * (2.5 / f.z());
        Eigen::Matrix2d A;
        Eigen::Matrix2f A_f;
        ASSERT_TRUE(affineWarpCamera(cam, p_ref, T_cur_ref, &A));
        ASSERT_TRUE(affineWarpCamera(cam_f, p_ref.cast<float>(), T_cur_ref.rotationMatrix().cast<float>(),
                                     T_cur_ref.translation().cast<float>(), &A_f));
        EXPECT_LT((A_f.cast<double>() - A).norm(), 1e-5 * A.norm()) << u << " " << v;
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 3 * 9 * 7);
  // Behind the current camera there is no warp.
  const CameraF cam_f = CameraF::fromModel(euroc);
  Eigen::Matrix2f A_f;
  EXPECT_FALSE(affineWarpCamera(cam_f, Eigen::Vector3f(0.0f, 0.0f, 2.0f), Eigen::Matrix3f::Identity(),
                                Eigen::Vector3f(0.0f, 0.0f, -3.0f), &A_f));
}

}  // namespace
}  // namespace flyvo::vision
