#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "dataset_cameras.h"
#include "flyvo/frontend/sparse_image_align.h"
#include "flyvo/vision/fast.h"
#include "flyvo/vision/interpolate.h"
#include "terrain_scene.h"

namespace flyvo::frontend {
namespace {

double rotationDeg(const SE3& T) { return logSO3(T.unitQuaternion()).norm() * 180.0 / 3.14159265358979; }

TEST(SparseAlignJacobian, ProjectionJacobianMatchesCentralDifferences) {
  const float fx = 450.0f, fy = 440.0f;
  const std::vector<Eigen::Vector3f> points = {{0.3f, -0.2f, 2.0f}, {-1.1f, 0.7f, 3.5f}, {0.05f, 0.02f, 0.8f}};
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Matrix<float, 2, 6> J = projectionJacobian(p, fx, fy);
    for (int j = 0; j < 6; ++j) {
      const double eps = 1e-6;
      Vector6d xi = Vector6d::Zero();
      xi[j] = eps;
      auto proj = [&](const Vector6d& x) {
        const Eigen::Vector3d q = SE3::exp(x) * p.cast<double>();
        return Eigen::Vector2d(double{fx} * q.x() / q.z(), double{fy} * q.y() / q.z());
      };
      const Eigen::Vector2d num = (proj(xi) - proj(-xi)) / (2.0 * eps);
      for (int r = 0; r < 2; ++r) {
        EXPECT_NEAR(double{J(r, j)}, num[r], 1e-3 * std::max(1.0, std::abs(num[r])))
            << "row " << r << " col " << j << " point " << p.transpose();
      }
    }
  }
}

// On a linear ramp, bilinear interpolation is exact, so the precomputed photometric Jacobian
// of every patch pixel must equal the central difference of the interpolated reference
// intensity under a perturbation exp(xi) of the point.
TEST(SparseAlignJacobian, PatchJacobianMatchesCentralDifferences) {
  const CameraModel pin = testsupport::makeCamera(120, 100, 110.0, 100.0, 59.3, 50.6);
  CameraModel lens = pin;
  lens.distortion = DistortionModel::kRadTan;
  lens.d = {-0.28, 0.07, 2e-4, 2e-5};
  Image8 img(120, 100);
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 120; ++x) img.data()[y * 120 + x] = static_cast<std::uint8_t>(x + y + 3);
  vision::ImagePyramid pyr;
  ASSERT_TRUE(pyr.configure(120, 100, 2).isOk());
  ASSERT_TRUE(pyr.build(std::as_const(img).view()).isOk());
  const std::vector<Eigen::Vector3f> points = {{0.21f, -0.13f, 1.7f}, {-0.4f, 0.3f, 2.3f}};
  for (const CameraModel& cam : {pin, lens}) {
    SCOPED_TRACE(distortionModelName(cam.distortion));
    SparseImageAlign align;
    ASSERT_TRUE(align.configure(SparseAlignConfig{}, cam).isOk());
    const vision::CameraF camf = vision::CameraF::fromModel(cam);
    for (int level = 0; level < 2; ++level) {
      const vision::CameraF cl = camf.atLevel(level);
      for (int i = 0; i < 2; ++i) {
        for (int k = 0; k < SparseImageAlign::kPatchArea; ++k) {
          Eigen::Matrix<float, 1, 6> J;
          ASSERT_TRUE(align.referenceJacobian(pyr, points, level, i, k, &J));
          const Eigen::Vector2f offset(static_cast<float>(k % 4) - 1.5f, static_cast<float>(k / 4) - 1.5f);
          for (int j = 0; j < 6; ++j) {
            const double eps = 1e-3;
            Vector6d xi = Vector6d::Zero();
            xi[j] = eps;
            auto intensity = [&](const Vector6d& x) {
              const Eigen::Vector3f q =
                  (SE3::exp(x) * points[static_cast<std::size_t>(i)].cast<double>()).cast<float>();
              Eigen::Vector2f uv;
              EXPECT_TRUE(cl.project(q, &uv));
              uv += offset;
              return double{vision::interpolateBilinear(pyr.level(level), uv.x(), uv.y())};
            };
            const double num = (intensity(xi) - intensity(-xi)) / (2.0 * eps);
            EXPECT_NEAR(double{J[j]}, num, 0.05 + 2e-3 * std::abs(num))
                << "level " << level << " point " << i << " pixel " << k << " col " << j;
          }
        }
      }
    }
  }
}

class SparseAlignScene : public ::testing::Test {
 protected:
  virtual CameraModel camera() const { return testsupport::testCamera(); }

  void SetUp() override {
    cam_ = camera();
    const bool lens = cam_.distortion != DistortionModel::kNone;
    T_w_ref_ = testsupport::downwardPose({0.2, 0.1, 2.5}, 0.02, -0.01, 0.1);
    // About one frame at 70 Hz of brisk flight: 4 cm and 1.5 degrees.
    T_w_cur_ = T_w_ref_ * SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.026, Eigen::Vector3d(0.3, 1.0, 0.2).normalized())),
                              Eigen::Vector3d(0.035, -0.02, 0.015));
    const auto render = lens ? testsupport::renderGroundDistorted : testsupport::renderGround;
    render(cam_, T_w_ref_, &ref_img_);
    render(cam_, T_w_cur_, &cur_img_);
    ASSERT_TRUE(ref_.configure(cam_.width, cam_.height, 5).isOk());
    ASSERT_TRUE(cur_.configure(cam_.width, cam_.height, 5).isOk());
    ASSERT_TRUE(ref_.build(std::as_const(ref_img_).view()).isOk());
    ASSERT_TRUE(cur_.build(std::as_const(cur_img_).view()).isOk());
    vision::FastGridDetector det;
    vision::FastGridConfig dc;
    dc.max_corners = 150;
    ASSERT_TRUE(det.configure(dc).isOk());
    std::vector<vision::Corner> corners(150);
    const int n = det.detect(ref_, corners);
    ASSERT_GE(n, 100);
    for (int i = 0; i < n; ++i) {
      Eigen::Vector3d p_w;
      const auto ray = lens ? testsupport::rayToGroundDistorted : testsupport::rayToGround;
      const double depth =
          ray(cam_, T_w_ref_, corners[static_cast<std::size_t>(i)].u, corners[static_cast<std::size_t>(i)].v, &p_w);
      ASSERT_GT(depth, 0.0);
      p_ref_.push_back((T_w_ref_.inverse() * p_w).cast<float>());
    }
    T_true_ = T_w_cur_.inverse() * T_w_ref_;
  }

  SparseAlignStats run(SE3* T, const SparseAlignConfig& cfg = SparseAlignConfig{}) { return run(T, cfg, cam_); }
  SparseAlignStats run(SE3* T, const SparseAlignConfig& cfg, const CameraModel& cam) {
    SparseImageAlign align;
    EXPECT_TRUE(align.configure(cfg, cam).isOk());
    return align.align(ref_, cur_, p_ref_, T);
  }

  // The same bounds on every camera (the pinhole scene's and the lens's).
  void expectConvergesFromZeroMotion();
  void expectConvergesFromPerturbedPose();

  CameraModel cam_;
  SE3 T_w_ref_, T_w_cur_, T_true_;
  Image8 ref_img_, cur_img_;
  vision::ImagePyramid ref_, cur_;
  std::vector<Eigen::Vector3f> p_ref_;
};

void SparseAlignScene::expectConvergesFromZeroMotion() {
  SE3 T;  // identity: the tracker's prior without a motion model
  const SparseAlignStats s = run(&T);
  const SE3 err = T_true_.inverse() * T;
  EXPECT_TRUE(s.converged);
  EXPECT_LT(err.translation().norm(), 0.004) << "initial error 4.3 cm";
  EXPECT_LT(rotationDeg(err), 0.1) << "initial error 1.5 deg";
  EXPECT_GE(s.valid_patches, 100);
}

void SparseAlignScene::expectConvergesFromPerturbedPose() {
  Vector6d d;
  d << -0.03, 0.02, 0.02, 0.01, -0.015, 0.02;
  SE3 T = T_true_ * SE3::exp(d);
  run(&T);
  const SE3 err = T_true_.inverse() * T;
  EXPECT_LT(err.translation().norm(), 0.004);
  EXPECT_LT(rotationDeg(err), 0.1);
}

TEST_F(SparseAlignScene, ConvergesFromZeroMotion) { expectConvergesFromZeroMotion(); }

TEST_F(SparseAlignScene, ConvergesFromPerturbedPose) { expectConvergesFromPerturbedPose(); }

// The robust weight must reject patches whose depth is wrong. Run down to level 1: at the
// default finest level (2, a quarter of the resolution) these outliers sit only ~1.2 px off,
// inside every patch's basin, and they bias the estimate by ~3 cm (measured); the tracker's
// feature alignment and pose refinement then remove them by reprojection error.
TEST_F(SparseAlignScene, RobustToWrongDepths) {
  for (std::size_t i = 0; i < p_ref_.size(); i += 5) p_ref_[i] *= 0.6f;  // 20% outliers
  SE3 T;
  SparseAlignConfig cfg;
  cfg.min_level = 1;
  run(&T, cfg);
  const SE3 err = T_true_.inverse() * T;
  EXPECT_LT(err.translation().norm(), 0.008);
  EXPECT_LT(rotationDeg(err), 0.2);
}

TEST_F(SparseAlignScene, DeterministicBitForBit) {
  SE3 a, b;
  run(&a);
  run(&b);
  EXPECT_EQ(a.translation(), b.translation());
  EXPECT_EQ(a.unitQuaternion().coeffs(), b.unitQuaternion().coeffs());
}

// The same scene through EuRoC cam0's radtan lens, aligned on the raw images: the patch
// Jacobians carry the lens's, and every projection goes through it.
class SparseAlignDistortedScene : public SparseAlignScene {
 protected:
  CameraModel camera() const override {
    CameraModel cam = testsupport::testCamera();
    cam.distortion = DistortionModel::kRadTan;
    cam.d = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05};
    return cam;
  }
};

TEST_F(SparseAlignDistortedScene, ConvergesOnTheRawImageFromZeroMotion) { expectConvergesFromZeroMotion(); }

TEST_F(SparseAlignDistortedScene, ConvergesOnTheRawImageFromPerturbedPose) { expectConvergesFromPerturbedPose(); }

// The lens matters: the same raw images aligned as if they were pinhole land far off.
TEST_F(SparseAlignDistortedScene, IgnoringTheLensLandsOff) {
  CameraModel pinhole = cam_;
  pinhole.distortion = DistortionModel::kNone;
  pinhole.d = {};
  SE3 T_lens, T_pin;
  run(&T_lens);
  run(&T_pin, SparseAlignConfig{}, pinhole);
  const double err_lens = (T_true_.inverse() * T_lens).translation().norm();
  const double err_pin = (T_true_.inverse() * T_pin).translation().norm();
  std::printf("raw radtan images: translation error %.4f m through the lens, %.4f m as pinhole\n", err_lens, err_pin);
  EXPECT_GT(err_pin, 3.0 * err_lens);
}

TEST(SparseAlignConfigTest, RejectsBadLevels) {
  SparseImageAlign align;
  SparseAlignConfig cfg;
  cfg.min_level = 3;
  cfg.max_level = 2;
  const Status s = align.configure(cfg, testsupport::testCamera());
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("min_level"), std::string::npos);
}

}  // namespace
}  // namespace flyvo::frontend
