#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "euroc_camera.h"
#include "flyvo/vision/camera_f.h"
#include "flyvo/vision/fast.h"
#include "flyvo/vision/interpolate.h"
#include "flyvo/vision/patch.h"
#include "flyvo/vision/pyramid.h"
#include "terrain_scene.h"

namespace flyvo::vision {
namespace {

ImageView8 V(const Image8& img) { return img.view(); }

// I(u, v) = a u + b v + c, exact under bilinear interpolation.
Image8 ramp(int w, int h, double a, double b, double c) {
  Image8 img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.data()[y * w + x] = static_cast<std::uint8_t>(a * x + b * y + c);
  return img;
}

TEST(Pyramid, LevelSizesIncludingOddWidth) {
  ImagePyramid pyr;
  ASSERT_TRUE(pyr.configure(1226, 370, 4).isOk());
  Image8 img = ramp(1226, 370, 0.1, 0.3, 5.0);
  ASSERT_TRUE(pyr.build(V(img)).isOk());
  EXPECT_EQ(pyr.level(1).width, 613);
  EXPECT_EQ(pyr.level(1).height, 185);
  EXPECT_EQ(pyr.level(3).width, 153);
  EXPECT_EQ(pyr.level(3).height, 46);
}

TEST(Pyramid, HalfSampleAveragesBlocksAndMatchesCoordinateConvention) {
  ImagePyramid pyr;
  ASSERT_TRUE(pyr.configure(64, 48, 3).isOk());
  Image8 img = ramp(64, 48, 2.0, 1.0, 3.0);  // max 2*63 + 47 + 3 = 176, no clamping
  ASSERT_TRUE(pyr.build(V(img)).isOk());
  const ImageView8 l1 = pyr.level(1);
  for (int y = 0; y < l1.height; ++y) {
    for (int x = 0; x < l1.width; ++x) {
      const ImageView8 l0 = pyr.level(0);
      const int sum =
          l0.at(2 * x, 2 * y) + l0.at(2 * x + 1, 2 * y) + l0.at(2 * x, 2 * y + 1) + l0.at(2 * x + 1, 2 * y + 1);
      ASSERT_EQ(l1.at(x, y), (sum + 2) / 4);
      // The level-1 pixel (x, y) sits at level-0 position baseFromLevel(x, 1).
      const double expected = 2.0 * double{baseFromLevel(static_cast<float>(x), 1)} +
                              1.0 * double{baseFromLevel(static_cast<float>(y), 1)} + 3.0;
      EXPECT_NEAR(l1.at(x, y), expected, 0.51);
    }
  }
  EXPECT_NEAR(levelFromBase(baseFromLevel(7.25f, 2), 2), 7.25f, 1e-5f);
}

TEST(Pyramid, RejectsBadSizes) {
  ImagePyramid pyr;
  EXPECT_EQ(pyr.configure(64, 48, 0).code(), Errc::kInvalid);
  EXPECT_EQ(pyr.configure(64, 48, 7).code(), Errc::kInvalid);
  EXPECT_EQ(pyr.configure(40, 40, 4).code(), Errc::kInvalid);  // coarsest 5x5
  ASSERT_TRUE(pyr.configure(64, 48, 2).isOk());
  Image8 wrong(63, 48);
  const Status s = pyr.build(V(wrong));
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("63x48"), std::string::npos) << s.message();
}

TEST(Interpolate, ExactOnRamp) {
  Image8 img = ramp(40, 30, 2.0, 3.0, 10.0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> uu(0.0f, 38.99f), vv(0.0f, 28.99f);
  for (int i = 0; i < 200; ++i) {
    const float u = uu(rng), v = vv(rng);
    ASSERT_TRUE(isInsideForInterpolation(V(img), u, v));
    EXPECT_NEAR(interpolateBilinear(V(img), u, v), 2.0f * u + 3.0f * v + 10.0f, 1e-3f);
  }
  EXPECT_FALSE(isInsideForInterpolation(V(img), 39.0f, 5.0f));
  EXPECT_FALSE(isInsideForInterpolation(V(img), -0.1f, 5.0f));
}

TEST(Patch, ExtractAndAffineWarpOnRamp) {
  Image8 img = ramp(60, 60, 1.0, 2.0, 4.0);  // integer slopes: exact after uint8 rounding
  float patch[64];
  ASSERT_TRUE(extractPatch(V(img), 20.3f, 30.7f, 8, patch));
  for (int r = 0; r < 8; ++r)
    for (int c = 0; c < 8; ++c)
      EXPECT_NEAR(patch[r * 8 + c], 1.0f * (20.3f + c - 3.5f) + 2.0f * (30.7f + r - 3.5f) + 4.0f, 1e-3f);

  Eigen::Matrix2f A;
  A << 1.2f, 0.3f, -0.2f, 0.9f;
  const Eigen::Vector2f px(25.6f, 28.1f);
  ASSERT_TRUE(warpAffinePatch(V(img), A, px, 8, patch));
  for (int r = 0; r < 8; ++r) {
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector2f p = px + A * Eigen::Vector2f(c - 3.5f, r - 3.5f);
      EXPECT_NEAR(patch[r * 8 + c], 1.0f * p.x() + 2.0f * p.y() + 4.0f, 1e-3f);
    }
  }
  EXPECT_FALSE(extractPatch(V(img), 2.0f, 30.0f, 8, patch));
  EXPECT_FALSE(warpAffinePatch(V(img), 3.0f * A, Eigen::Vector2f(50.0f, 30.0f), 8, patch));
}

TEST(Patch, AffineWarpOfGroundPlane) {
  const CameraModel cam = testsupport::testCamera();
  const Eigen::Vector2d px(400.0, 260.0);
  Eigen::Matrix2d A;
  // Moving along the optical axis to half the depth doubles the patch.
  const SE3 T_cur_ref(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.0, 0.0, -1.0));
  ASSERT_TRUE(affineWarpPinhole(cam, px, 2.0, T_cur_ref, 4.0, &A));
  EXPECT_NEAR((A - 2.0 * Eigen::Matrix2d::Identity()).norm(), 0.0, 1e-9);
  EXPECT_EQ(bestSearchLevel(A, 3), 1);
  // A rotation about the optical axis rotates the patch.
  const SE3 T_rot(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())), Eigen::Vector3d::Zero());
  ASSERT_TRUE(affineWarpPinhole(cam, Eigen::Vector2d(cam.cx, cam.cy), 2.0, T_rot, 4.0, &A));
  EXPECT_NEAR(A(0, 0), std::cos(0.3), 1e-6);
  EXPECT_NEAR(A(1, 0), std::sin(0.3), 1e-6);
  EXPECT_EQ(bestSearchLevel(A, 3), 0);
}

// The lenses CameraF must project through: EuRoC cam0's radtan, a UZH-like stronger radtan,
// an equidistant fisheye and an FOV lens, all at 752x480.
std::vector<CameraModel> lensCameras() {
  const CameraModel radtan = testsupport::eurocCam0();
  CameraModel uzh = radtan;
  uzh.d = {-0.40, 0.17, -4e-4, 6e-4};
  CameraModel fisheye = radtan;
  fisheye.distortion = DistortionModel::kEquidistant;
  fisheye.d = {-0.0137, 0.0036, -0.0045, 0.0011};
  CameraModel fov = radtan;
  fov.distortion = DistortionModel::kFov;
  fov.d = {0.93, 0.0, 0.0, 0.0};
  return {radtan, uzh, fisheye, fov};
}

// A point of the camera frame seen at pixel (u, v) of `cam`, at depth z.
Eigen::Vector3d pointAtPixel(const CameraModel& cam, double u, double v, double z) {
  Eigen::Vector3d f;
  EXPECT_TRUE(cam.unproject(Eigen::Vector2d(u, v), &f));
  return f * (z / f.z());
}

TEST(CameraF, PinholeIsThePinholeClosedForm) {
  const CameraModel cam = testsupport::testCamera();
  for (int level = 0; level < 3; ++level) {
    const CameraF c = CameraF::fromModel(cam).atLevel(level);
    const float s = 1.0f / static_cast<float>(1 << level);
    EXPECT_FALSE(c.distorted());
    EXPECT_EQ(c.fx, static_cast<float>(cam.fx) * s);
    EXPECT_EQ(c.cx, (static_cast<float>(cam.cx) + 0.5f) * s - 0.5f);
    const Eigen::Vector3f p(0.31f, -0.22f, 1.7f);
    Eigen::Vector2f uv;
    ASSERT_TRUE(c.project(p, &uv));
    const float iz = 1.0f / p.z();
    EXPECT_EQ(uv.x(), c.fx * p.x() * iz + c.cx);
    EXPECT_EQ(uv.y(), c.fy * p.y() * iz + c.cy);
  }
}

// Over the whole image and at every pyramid level: the float projection agrees with
// CameraModel's double one, its Jacobian (lens included) with central differences of that
// projection, and unprojectToPlane inverts it.
TEST(CameraF, ProjectionJacobianAndUnprojectionThroughTheLens) {
  for (const CameraModel& cam : lensCameras()) {
    SCOPED_TRACE(distortionModelName(cam.distortion));
    for (int level = 0; level < 3; ++level) {
      const CameraF c = CameraF::fromModel(cam).atLevel(level);
      ASSERT_TRUE(c.distorted());
      const CameraModel& m = c.model;
      EXPECT_DOUBLE_EQ(m.fx, cam.fx / (1 << level));
      int checked = 0;
      double worst_px = 0.0, worst_jac = 0.0, worst_round_trip = 0.0;
      for (double v = 2.0; v < m.height - 2.0; v += 0.1 * m.height) {
        for (double u = 2.0; u < m.width - 2.0; u += 0.1 * m.width) {
          const Eigen::Vector3d p = pointAtPixel(m, u, v, 1.3 + 0.001 * u);
          Eigen::Vector2f uv;
          Eigen::Matrix<float, 2, 3> J;
          ASSERT_TRUE(c.projectWithJacobian(p.cast<float>(), &uv, &J)) << u << " " << v;
          Eigen::Vector2f uv_only;
          ASSERT_TRUE(c.project(p.cast<float>(), &uv_only));
          EXPECT_EQ(uv, uv_only);
          worst_px = std::max(worst_px, (uv.cast<double>() - Eigen::Vector2d(u, v)).norm());
          for (int j = 0; j < 3; ++j) {
            const double eps = 1e-6;
            Eigen::Vector3d dp = Eigen::Vector3d::Zero();
            dp[j] = eps;
            Eigen::Vector2d a, b;
            ASSERT_TRUE(m.project(p + dp, &a) && m.project(p - dp, &b));
            const Eigen::Vector2d num = (a - b) / (2.0 * eps);
            worst_jac = std::max(worst_jac, (J.col(j).cast<double>() - num).norm() / std::max(1.0, num.norm()));
          }
          Eigen::Vector3f plane;
          ASSERT_TRUE(c.unprojectToPlane(uv, &plane));
          EXPECT_EQ(plane.z(), 1.0f);
          Eigen::Vector2f back;
          ASSERT_TRUE(c.project(plane, &back));
          worst_round_trip = std::max(worst_round_trip, (back - uv).cast<double>().norm());
          ++checked;
        }
      }
      EXPECT_GE(checked, 81);
      // Float against double: pixel coordinates in the hundreds round at ~3e-5 px.
      EXPECT_LT(worst_px, 1e-3) << "level " << level;
      EXPECT_LT(worst_jac, 1e-3) << "level " << level;
      EXPECT_LT(worst_round_trip, 1e-3) << "level " << level;
    }
  }
}

TEST(CameraF, RefusesPointsBehindAndBeyondTheFold) {
  CameraModel cam = lensCameras()[0];
  cam.d = {-0.5, 0.0, 0.0, 0.0};  // r (1 - r^2 / 2) stops growing at r = 0.82
  const CameraF c = CameraF::fromModel(cam);
  Eigen::Vector2f uv;
  Eigen::Matrix<float, 2, 3> J;
  EXPECT_FALSE(c.project(Eigen::Vector3f(0.1f, 0.1f, -1.0f), &uv));
  EXPECT_FALSE(c.projectWithJacobian(Eigen::Vector3f(0.1f, 0.1f, 0.0f), &uv, &J));
  EXPECT_TRUE(c.project(Eigen::Vector3f(0.7f, 0.0f, 1.0f), &uv));
  for (const float x : {1.0f, 2.0f}) {  // past the fold; at 2 the radial factor is negative
    EXPECT_FALSE(c.project(Eigen::Vector3f(x, 0.0f, 1.0f), &uv)) << x;
    EXPECT_FALSE(c.projectWithJacobian(Eigen::Vector3f(0.0f, x, 1.0f), &uv, &J)) << x;
    Eigen::Vector2d uv_d;
    EXPECT_FALSE(c.model.project(Eigen::Vector3d(x, 0.0, 1.0), &uv_d)) << x;
  }
}

// The analytic warp through the lens against finite differences of the same map (reference
// pixel -> ray at the point's depth -> current pixel) with a small step.
TEST(Patch, AffineWarpThroughTheLensMatchesFiniteDifferences) {
  const SE3 T_cur_ref(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.2, 1.0, 0.4).normalized())),
                      Eigen::Vector3d(0.15, -0.05, -0.3));
  for (const CameraModel& cam : lensCameras()) {
    SCOPED_TRACE(distortionModelName(cam.distortion));
    for (const Eigen::Vector2d& px_ref :
         {Eigen::Vector2d(60.0, 50.0), Eigen::Vector2d(370.0, 250.0), Eigen::Vector2d(690.0, 420.0)}) {
      const Eigen::Vector3d p_ref = pointAtPixel(cam, px_ref.x(), px_ref.y(), 2.0);
      Eigen::Matrix2d A;
      ASSERT_TRUE(affineWarpCamera(cam, p_ref, T_cur_ref, &A));
      auto curPixel = [&](const Eigen::Vector2d& px) {
        const Eigen::Vector3d p = pointAtPixel(cam, px.x(), px.y(), 2.0);
        Eigen::Vector2d uv;
        EXPECT_TRUE(cam.project(T_cur_ref * p, &uv));
        return uv;
      };
      const double h = 1e-3;
      for (int axis = 0; axis < 2; ++axis) {
        const Eigen::Vector2d d = Eigen::Vector2d::Unit(axis) * h;
        const Eigen::Vector2d num = (curPixel(px_ref + d) - curPixel(px_ref - d)) / (2.0 * h);
        EXPECT_NEAR((A.col(axis) - num).norm(), 0.0, 1e-5) << px_ref.transpose() << " axis " << axis;
      }
    }
  }
  // Without a lens it is the pinhole warp up to its finite-difference step.
  const CameraModel pin = testsupport::testCamera();
  const Eigen::Vector2d px(400.0, 260.0);
  Eigen::Matrix2d A, A_pin;
  ASSERT_TRUE(affineWarpCamera(pin, pointAtPixel(pin, px.x(), px.y(), 2.0), T_cur_ref, &A));
  ASSERT_TRUE(affineWarpPinhole(pin, px, 2.0, T_cur_ref, 0.01, &A_pin));
  EXPECT_NEAR((A - A_pin).norm(), 0.0, 1e-4);
}

TEST(Fast, SquareCornersYesEdgesAndFlatNo) {
  Image8 img(40, 40);
  std::fill(img.data(), img.data() + 1600, std::uint8_t{50});
  for (int y = 10; y < 30; ++y)
    for (int x = 10; x < 30; ++x) img.data()[y * 40 + x] = 200;
  EXPECT_TRUE(isFast9Corner(V(img), 10, 10, 20));  // inside the corner
  EXPECT_TRUE(isFast9Corner(V(img), 29, 29, 20));
  EXPECT_FALSE(isFast9Corner(V(img), 10, 20, 20));   // straight edge
  EXPECT_FALSE(isFast9Corner(V(img), 20, 20, 20));   // flat inside
  EXPECT_FALSE(isFast9Corner(V(img), 5, 5, 20));     // flat outside
  EXPECT_FALSE(isFast9Corner(V(img), 10, 10, 160));  // contrast 150 < threshold
  EXPECT_GT(shiTomasiScore(V(img), 10, 10), 10.0f * shiTomasiScore(V(img), 10, 20) + 1.0f);
}

class DetectorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const CameraModel cam = testsupport::testCamera();
    testsupport::renderGround(cam, testsupport::downwardPose({0.3, -0.2, 2.5}, 0.05, -0.03, 0.2), &img_);
    ASSERT_TRUE(pyr_.configure(cam.width, cam.height, 4).isOk());
    ASSERT_TRUE(pyr_.build(V(img_)).isOk());
  }
  Image8 img_;
  ImagePyramid pyr_;
};

TEST_F(DetectorTest, OnePerCellCappedSortedDeterministic) {
  FastGridDetector det;
  FastGridConfig cfg;
  cfg.max_corners = 150;
  ASSERT_TRUE(det.configure(cfg).isOk());
  std::vector<Corner> out(300);
  const int n = det.detect(pyr_, out);
  EXPECT_GE(n, 100) << "the rendered ground should fill most of the 570 cells";
  EXPECT_LE(n, 150);
  std::set<int> cells;
  for (int i = 0; i < n; ++i) {
    EXPECT_TRUE(cells.insert(det.cellOf(out[i].u, out[i].v)).second) << "two corners in one cell";
    EXPECT_GE(out[i].u, 8.0f);
    EXPECT_LT(out[i].u, 752.0f - 8.0f);
    if (i > 0) {
      EXPECT_GE(out[i - 1].score, out[i].score);
    }
    ASSERT_TRUE(out[i].level == 0 || out[i].level == 1 || out[i].level == 2);
  }
  std::vector<Corner> again(300);
  ASSERT_EQ(det.detect(pyr_, again), n);
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(out[i].u, again[i].u);
    EXPECT_EQ(out[i].score, again[i].score);
  }
  // Occupied cells receive nothing.
  for (int i = 0; i < 20; ++i) det.setOccupied(out[i].u, out[i].v);
  const int m = det.detect(pyr_, again);
  std::set<int> blocked;
  for (int i = 0; i < 20; ++i) blocked.insert(det.cellOf(out[i].u, out[i].v));
  for (int i = 0; i < m; ++i) EXPECT_EQ(blocked.count(det.cellOf(again[i].u, again[i].v)), 0u);
}

// shiTomasiScore sums integer gradients; this is the float sum it replaced. The halves of
// integer differences and their products are exact in float, so the two must agree bit for
// bit (the detector's choice of corners depends on exact ties and order).
float floatShiTomasi(const ImageView8& img, int x, int y) {
  float a = 0.0f, b = 0.0f, c = 0.0f;
  for (int dy = -4; dy < 4; ++dy) {
    const std::uint8_t* p = img.data + (y + dy) * img.stride + x - 4;
    for (int dx = 0; dx < 8; ++dx) {
      const float gx = 0.5f * static_cast<float>(p[dx + 1] - p[dx - 1]);
      const float gy = 0.5f * static_cast<float>(p[dx + img.stride] - p[dx - img.stride]);
      a += gx * gx;
      b += gx * gy;
      c += gy * gy;
    }
  }
  a *= 1.0f / 64.0f;
  b *= 1.0f / 64.0f;
  c *= 1.0f / 64.0f;
  return 0.5f * (a + c - std::sqrt((a - c) * (a - c) + 4.0f * b * b));
}

TEST_F(DetectorTest, ShiTomasiScoreEqualsTheFloatSumExactly) {
  const ImageView8 img = pyr_.level(0);
  Image8 noise(64, 64);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> grey(0, 255);
  for (int i = 0; i < 64 * 64; ++i) noise.data()[i] = static_cast<std::uint8_t>(grey(rng));
  for (int y = 8; y < img.height - 8; y += 7)
    for (int x = 8; x < img.width - 8; x += 5) ASSERT_EQ(shiTomasiScore(img, x, y), floatShiTomasi(img, x, y));
  for (int y = 5; y < 59; ++y)
    for (int x = 5; x < 59; ++x) ASSERT_EQ(shiTomasiScore(V(noise), x, y), floatShiTomasi(V(noise), x, y));
}

// isFast9Corner (the vector segment test inside the image, the scalar one at its right edge)
// against FAST-9 by its definition on every pixel of the rendered ground and its pyramid.
TEST_F(DetectorTest, SegmentTestIsFast9OnEveryPixel) {
  constexpr int kX[16] = {0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1};
  constexpr int kY[16] = {-3, -3, -2, -1, 0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3};
  long corners = 0;
  for (int level = 0; level < pyr_.levels(); ++level) {
    const ImageView8 img = pyr_.level(level);
    for (const int threshold : {5, 20, 40}) {
      for (int y = 3; y < img.height - 3; ++y) {
        for (int x = 3; x < img.width - 3; ++x) {
          bool ref = false;
          for (int start = 0; start < 16 && !ref; ++start) {
            int bright = 0, dark = 0;
            for (int k = 0; k < 9; ++k) {
              const int i = (start + k) % 16;
              const int d = img.at(x + kX[i], y + kY[i]) - img.at(x, y);
              bright += d > threshold ? 1 : 0;
              dark += d < -threshold ? 1 : 0;
            }
            ref = bright == 9 || dark == 9;
          }
          ASSERT_EQ(isFast9Corner(img, x, y, threshold), ref) << "level " << level << " at " << x << "," << y;
          corners += ref ? 1 : 0;
        }
      }
    }
  }
  EXPECT_GT(corners, 1000);
}

// The detector (vector pretest, then the full test on the survivors) against a plain scan
// of every pixel with the full test and the float score: the same corners, in the same order.
TEST_F(DetectorTest, SameCornersAsAPlainScan) {
  FastGridConfig cfg;
  FastGridDetector det;
  ASSERT_TRUE(det.configure(cfg).isOk());
  for (int i = 0; i < 40; ++i) det.setOccupied(static_cast<float>(37 * i % 752), static_cast<float>(53 * i % 480));
  std::vector<Corner> out(300);
  const int n = det.detect(pyr_, out);
  std::vector<Corner> best(static_cast<std::size_t>(det.gridCols() * det.gridRows()));
  std::vector<bool> occupied(best.size(), false);
  for (int i = 0; i < 40; ++i)
    occupied[static_cast<std::size_t>(det.cellOf(static_cast<float>(37 * i % 752), static_cast<float>(53 * i % 480)))] =
        true;
  for (int level = 0; level < cfg.levels; ++level) {
    const ImageView8 img = pyr_.level(level);
    for (int y = 8; y < img.height - 8; ++y) {
      for (int x = 8; x < img.width - 8; ++x) {
        if (!isFast9Corner(img, x, y, cfg.threshold)) continue;
        const float u = baseFromLevel(static_cast<float>(x), level), v = baseFromLevel(static_cast<float>(y), level);
        const auto cell = static_cast<std::size_t>(det.cellOf(u, v));
        if (occupied[cell]) continue;
        const float score = floatShiTomasi(img, x, y);
        if (score > best[cell].score) best[cell] = Corner{u, v, score, level};
      }
    }
  }
  std::vector<Corner> ref;
  for (const Corner& c : best)
    if (c.score >= cfg.min_score && c.score > 0.0f) ref.push_back(c);
  std::stable_sort(ref.begin(), ref.end(), [](const Corner& a, const Corner& b) { return a.score > b.score; });
  ASSERT_EQ(n, std::min<int>(static_cast<int>(ref.size()), cfg.max_corners));
  ASSERT_GT(n, 100);
  // partial_sort is not stable: compare as sets of (cell, score, level).
  std::set<std::tuple<int, float, int>> a, b;
  for (int i = 0; i < n; ++i) {
    a.insert({det.cellOf(out[static_cast<std::size_t>(i)].u, out[static_cast<std::size_t>(i)].v),
              out[static_cast<std::size_t>(i)].score, out[static_cast<std::size_t>(i)].level});
    b.insert({det.cellOf(ref[static_cast<std::size_t>(i)].u, ref[static_cast<std::size_t>(i)].v),
              ref[static_cast<std::size_t>(i)].score, ref[static_cast<std::size_t>(i)].level});
  }
  EXPECT_EQ(a, b);
}

TEST(FastConfig, RejectsBadValues) {
  FastGridDetector det;
  FastGridConfig cfg;
  cfg.cell_px = 2;
  EXPECT_EQ(det.configure(cfg).code(), Errc::kInvalid);
  cfg = FastGridConfig{};
  cfg.threshold = 0;
  const Status s = det.configure(cfg);
  EXPECT_NE(s.message().find("threshold"), std::string::npos);
}

}  // namespace
}  // namespace flyvo::vision
