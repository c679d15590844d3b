#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "alloc_counter.h"
#include "dataset_cameras.h"
#include "euroc_camera.h"
#include "flyvo/camera/camera_model.h"

namespace flyvo {
namespace {

using testsupport::eurocCam0;

using testsupport::kittiP0Cam;
using testsupport::makeCamera;
using testsupport::tumMonoFovCam;
using testsupport::tumviFisheyeCam;
using testsupport::uzhVamrCam;

// A narrower fisheye (corners at about 72 deg) with larger coefficients, so each term of the
// polynomial matters.
CameraModel strongFisheyeCam() {
  return makeCamera(640, 480, 320.0, 319.0, 321.3, 238.7, DistortionModel::kEquidistant, {-0.05, 0.03, -0.012, 0.002});
}

std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", v);
  return buf;
}

cv::Matx33d cvK(const CameraModel& cam) { return {cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0}; }
cv::Vec4d cvD(const CameraModel& cam) { return {cam.d[0], cam.d[1], cam.d[2], cam.d[3]}; }

// Random points in front of the camera whose undistorted normalised radius is below r_max.
std::vector<cv::Point3d> randomPoints(std::mt19937& rng, double r_max, int n) {
  std::uniform_real_distribution<double> u(-r_max, r_max);
  std::uniform_real_distribution<double> depth(0.2, 30.0);
  std::vector<cv::Point3d> pts;
  while (static_cast<int>(pts.size()) < n) {
    const double x = u(rng), y = u(rng);
    if (x * x + y * y > r_max * r_max) continue;
    const double z = depth(rng);
    pts.emplace_back(x * z, y * z, z);
  }
  return pts;
}

void expectProjectMatches(const CameraModel& cam, const std::vector<cv::Point3d>& pts,
                          const std::vector<cv::Point2d>& expected, double tol_px) {
  ASSERT_EQ(pts.size(), expected.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    Eigen::Vector2d uv;
    ASSERT_TRUE(cam.project({pts[i].x, pts[i].y, pts[i].z}, &uv)) << "point " << i;
    const double err = std::hypot(uv.x() - expected[i].x, uv.y() - expected[i].y);
    worst = std::max(worst, err);
    ASSERT_LT(err, tol_px) << "point " << i << " (" << pts[i].x << ", " << pts[i].y << ", " << pts[i].z << ")";
  }
  ::testing::Test::RecordProperty("worst_px", sci(worst));
}

TEST(CameraProject, RadTanMatchesOpenCvProjectPoints) {
  std::mt19937 rng(1);
  for (const CameraModel& cam : {eurocCam0(), uzhVamrCam()}) {
    // r up to 1.4 covers the image corners (about 1.33 for EuRoC) and a little beyond.
    const std::vector<cv::Point3d> pts = randomPoints(rng, 1.4, 2000);
    std::vector<cv::Point2d> cv_uv;
    cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cvK(cam), cvD(cam), cv_uv);
    expectProjectMatches(cam, pts, cv_uv, 1e-9);
  }
}

TEST(CameraProject, EquidistantMatchesOpenCvFisheye) {
  std::mt19937 rng(2);
  for (const CameraModel& cam : {tumviFisheyeCam(), strongFisheyeCam()}) {
    // r = tan(80 deg): nearly the whole forward hemisphere.
    const std::vector<cv::Point3d> pts = randomPoints(rng, std::tan(80.0 * M_PI / 180.0), 2000);
    std::vector<cv::Point2d> cv_uv;
    cv::fisheye::projectPoints(pts, cv_uv, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cvK(cam), cvD(cam));
    expectProjectMatches(cam, pts, cv_uv, 1e-9);
  }
}

TEST(CameraProject, FovMatchesHandWorkedValue) {
  // (0.6, -0.3, 1.2): r = |(0.5, -0.25)| = 0.5590170, r_d = atan(2 r tan(omega / 2)) / omega
  // = 0.5092727; pixel = f * (r_d / r) * (x, y) + c, worked out independently in Python.
  Eigen::Vector2d uv;
  ASSERT_TRUE(tumMonoFovCam().project({0.6, -0.3, 1.2}, &uv));
  EXPECT_NEAR(uv.x(), 850.4104830803155, 1e-9);
  EXPECT_NEAR(uv.y(), 400.61366928698396, 1e-9);
}

TEST(CameraUnproject, FovRefusesRaysAtOrBeyondNinetyDegrees) {
  // omega r_d = pi/2 is a ray parallel to the image plane; a pixel beyond has no preimage.
  const CameraModel cam = tumMonoFovCam();
  const double r_d_edge = M_PI / 2.0 / cam.d[0];
  Eigen::Vector3d f;
  EXPECT_TRUE(cam.unproject({cam.cx + 0.999 * r_d_edge * cam.fx, cam.cy}, &f));
  EXPECT_GT(f.z(), 0.0);
  EXPECT_FALSE(cam.unproject({cam.cx + 1.001 * r_d_edge * cam.fx, cam.cy}, &f));
}

TEST(CameraProject, NoneIsPlainPinhole) {
  const CameraModel cam = kittiP0Cam();
  Eigen::Vector2d uv;
  ASSERT_TRUE(cam.project({1.0, -0.5, 4.0}, &uv));
  EXPECT_NEAR(uv.x(), 707.0912 * 0.25 + 601.8873, 1e-12);
  EXPECT_NEAR(uv.y(), 707.0912 * -0.125 + 183.1104, 1e-12);
}

TEST(CameraProject, RejectsPointsBehindOrOnTheCameraPlane) {
  for (const CameraModel& cam : {kittiP0Cam(), eurocCam0(), tumviFisheyeCam()}) {
    Eigen::Vector2d uv(-1.0, -1.0);
    EXPECT_FALSE(cam.project({0.1, 0.2, -1.0}, &uv)) << distortionModelName(cam.distortion);
    EXPECT_FALSE(cam.project({0.1, 0.2, 0.0}, &uv)) << distortionModelName(cam.distortion);
  }
}

TEST(CameraProject, RadTanRejectsTheFoldedRegion) {
  // With k1 = -0.28 and no k2, r_d = r (1 + k1 r^2) peaks at r = 1/sqrt(3 * 0.28): beyond it
  // two directions share one pixel.
  CameraModel cam = eurocCam0();
  cam.d = {-0.28, 0.0, 0.0, 0.0};
  const double r_fold = 1.0 / std::sqrt(3.0 * 0.28);
  EXPECT_TRUE(cam.project({0.95 * r_fold, 0.0, 1.0}, nullptr));
  EXPECT_FALSE(cam.project({1.05 * r_fold, 0.0, 1.0}, nullptr));
}

// Undistorted normalised coordinates from OpenCV, iterated far enough to be exact.
TEST(CameraUnproject, RadTanMatchesOpenCvUndistortPoints) {
  for (const CameraModel& cam : {eurocCam0(), uzhVamrCam()}) {
    std::vector<cv::Point2d> px;
    for (int v = 0; v <= cam.height; v += 8) {
      for (int u = 0; u <= cam.width; u += 8) px.emplace_back(u, v);
    }
    std::vector<cv::Point2d> cv_xy;
    cv::undistortPoints(px, cv_xy, cvK(cam), cvD(cam), cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT, 2000, 0.0));
    for (std::size_t i = 0; i < px.size(); ++i) {
      Eigen::Vector3d f;
      ASSERT_TRUE(cam.unproject({px[i].x, px[i].y}, &f)) << px[i];
      EXPECT_NEAR(f.norm(), 1.0, 1e-12);
      // Compare on the normalised plane, scaled to pixels.
      EXPECT_NEAR(f.x() / f.z() * cam.fx, cv_xy[i].x * cam.fx, 1e-6) << px[i];
      EXPECT_NEAR(f.y() / f.z() * cam.fy, cv_xy[i].y * cam.fy, 1e-6) << px[i];
    }
  }
}

TEST(CameraUnproject, EquidistantMatchesOpenCvFisheyeUndistortPoints) {
  for (const CameraModel& cam : {tumviFisheyeCam(), strongFisheyeCam()}) {
    std::vector<cv::Point2d> px;
    for (int v = 0; v <= cam.height; v += 8) {
      for (int u = 0; u <= cam.width; u += 8) {
        // OpenCV's tan(theta) blows up towards 90 deg; compare where it is well conditioned.
        const double xd = (u - cam.cx) / cam.fx, yd = (v - cam.cy) / cam.fy;
        if (std::hypot(xd, yd) < 1.3) px.emplace_back(u, v);
      }
    }
    ASSERT_GT(px.size(), 1000u);
    std::vector<cv::Point2d> cv_xy;
    cv::fisheye::undistortPoints(px, cv_xy, cvK(cam), cvD(cam), cv::noArray(), cv::noArray(),
                                 cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 100, 1e-15));
    for (std::size_t i = 0; i < px.size(); ++i) {
      Eigen::Vector3d f;
      ASSERT_TRUE(cam.unproject({px[i].x, px[i].y}, &f)) << px[i];
      EXPECT_NEAR(f.norm(), 1.0, 1e-12);
      const double scale = std::max(1.0, std::hypot(cv_xy[i].x, cv_xy[i].y));
      EXPECT_NEAR(f.x() / f.z(), cv_xy[i].x, 1e-8 * scale) << px[i];
      EXPECT_NEAR(f.y() / f.z(), cv_xy[i].y, 1e-8 * scale) << px[i];
    }
  }
}

// Every pixel of the image (corners and far edges included) unprojects and projects back.
void expectRoundTripOverImage(const CameraModel& cam, double step) {
  double worst = 0.0;
  int checked = 0;
  for (double v = 0.0; v <= cam.height - 1 + 1e-9; v += step) {
    for (double u = 0.0; u <= cam.width - 1 + 1e-9; u += step) {
      const Eigen::Vector2d uv(u, v);
      Eigen::Vector3d f;
      ASSERT_TRUE(cam.unproject(uv, &f)) << "pixel (" << u << ", " << v << ")";
      Eigen::Vector2d back;
      ASSERT_TRUE(cam.project(f, &back)) << "pixel (" << u << ", " << v << ")";
      const double err = (back - uv).norm();
      worst = std::max(worst, err);
      ASSERT_LT(err, 1e-6) << "pixel (" << u << ", " << v << ")";
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
  ::testing::Test::RecordProperty("worst_px", sci(worst));
}

TEST(CameraRoundTrip, EurocRadTanWholeImage) { expectRoundTripOverImage(eurocCam0(), 1.0); }
TEST(CameraRoundTrip, UzhRadTanWholeImage) { expectRoundTripOverImage(uzhVamrCam(), 1.0); }
TEST(CameraRoundTrip, PinholeWholeImage) { expectRoundTripOverImage(kittiP0Cam(), 2.0); }
TEST(CameraRoundTrip, StrongFisheyeWholeImage) { expectRoundTripOverImage(strongFisheyeCam(), 1.0); }

TEST(CameraRoundTrip, FovWholeImageCircle) {
  // TUM monoVO's wide lens: the image corners lie beyond omega r_d = pi/2 (rays past 90 deg,
  // dark on the sensor). Pixels inside that circle round-trip; those outside are refused.
  const CameraModel cam = tumMonoFovCam();
  const double r_d_edge = M_PI / 2.0 / cam.d[0];
  int inside = 0, refused = 0;
  for (int v = 0; v < cam.height; v += 2) {
    for (int u = 0; u < cam.width; u += 2) {
      const Eigen::Vector2d uv(u, v);
      const double r_d = std::hypot((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy);
      Eigen::Vector3d f;
      const bool ok = cam.unproject(uv, &f);
      if (r_d < r_d_edge * 0.999) {
        ASSERT_TRUE(ok) << "pixel (" << u << ", " << v << ")";
        Eigen::Vector2d back;
        ASSERT_TRUE(cam.project(f, &back));
        ASSERT_LT((back - uv).norm(), 1e-6) << "pixel (" << u << ", " << v << ")";
        ++inside;
      } else if (r_d > r_d_edge * 1.001) {
        EXPECT_FALSE(ok) << "pixel (" << u << ", " << v << ") is beyond 90 degrees";
        ++refused;
      }
    }
  }
  EXPECT_GT(inside, 250000);
  EXPECT_GT(refused, 1000);
}

TEST(CameraRoundTrip, FisheyeWholeImageCircle) {
  // The corners of this 190-degree lens look behind the camera (theta >= 90 deg), which a
  // z-forward model cannot represent: those pixels must be refused, all others round-trip.
  const CameraModel cam = tumviFisheyeCam();
  const double t = M_PI / 2.0, t2 = t * t;
  const double theta_d_max = t * (1.0 + t2 * (cam.d[0] + t2 * (cam.d[1] + t2 * (cam.d[2] + t2 * cam.d[3]))));
  int inside = 0, refused = 0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector2d uv(u, v);
      const double theta_d = std::hypot((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy);
      Eigen::Vector3d f;
      const bool ok = cam.unproject(uv, &f);
      if (theta_d < theta_d_max - 1e-3) {
        ASSERT_TRUE(ok) << "pixel (" << u << ", " << v << ")";
        Eigen::Vector2d back;
        ASSERT_TRUE(cam.project(f, &back));
        ASSERT_LT((back - uv).norm(), 1e-6) << "pixel (" << u << ", " << v << ")";
        ++inside;
      } else if (theta_d > theta_d_max + 1e-3) {
        EXPECT_FALSE(ok) << "pixel (" << u << ", " << v << ") is behind the camera";
        ++refused;
      }
    }
  }
  EXPECT_GT(inside, 200000);
  EXPECT_GT(refused, 1000);
}

// d(uv)/d(p_c) against central differences, at points spread over the field of view.
void expectJacobianMatchesNumeric(const CameraModel& cam, double r_max, unsigned seed) {
  std::mt19937 rng(seed);
  const std::vector<cv::Point3d> pts = randomPoints(rng, r_max, 500);
  for (const cv::Point3d& q : pts) {
    const Eigen::Vector3d p(q.x, q.y, q.z);
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> J;
    ASSERT_TRUE(cam.project(p, &uv, &J));
    Eigen::Matrix<double, 2, 3> J_num;
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6 * std::max(1.0, std::abs(p[k]));
      Eigen::Vector3d pp = p, pm = p;
      pp[k] += h;
      pm[k] -= h;
      Eigen::Vector2d up, um;
      ASSERT_TRUE(cam.project(pp, &up));
      ASSERT_TRUE(cam.project(pm, &um));
      J_num.col(k) = (up - um) / (2.0 * h);
    }
    const double scale = std::max(1.0, J_num.norm());
    ASSERT_LT((J - J_num).norm(), 1e-6 * scale)
        << distortionModelName(cam.distortion) << " at p = " << p.transpose() << "\nJ =\n"
        << J << "\nnumeric =\n"
        << J_num;
  }
}

TEST(CameraJacobian, NoneMatchesCentralDifferences) { expectJacobianMatchesNumeric(kittiP0Cam(), 1.0, 3); }
TEST(CameraJacobian, RadTanMatchesCentralDifferences) {
  expectJacobianMatchesNumeric(eurocCam0(), 1.4, 4);
  // Tangential terms large enough that a wrong p1/p2 derivative cannot hide.
  CameraModel cam = eurocCam0();
  cam.d = {-0.2, 0.05, 0.01, -0.008};
  expectJacobianMatchesNumeric(cam, 1.2, 5);
}
TEST(CameraJacobian, EquidistantMatchesCentralDifferences) {
  expectJacobianMatchesNumeric(tumviFisheyeCam(), std::tan(80.0 * M_PI / 180.0), 6);
  expectJacobianMatchesNumeric(strongFisheyeCam(), 3.0, 7);
}
// On the optical axis (r = 0, a special case of every radial formula) the pixel is the
// principal point and d(uv)/d(p) = f * s0 / z, with s0 the model's radial scale at r = 0.
void expectOnAxisJacobian(const CameraModel& cam, double s0) {
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, 3> J;
  ASSERT_TRUE(cam.project({0.0, 0.0, 2.0}, &uv, &J));
  EXPECT_NEAR(uv.x(), cam.cx, 1e-12);
  EXPECT_NEAR(uv.y(), cam.cy, 1e-12);
  Eigen::Matrix<double, 2, 3> expected;
  expected << cam.fx * s0 / 2.0, 0.0, 0.0, 0.0, cam.fy * s0 / 2.0, 0.0;
  EXPECT_LT((J - expected).norm(), 1e-9) << J;
}

TEST(CameraJacobian, EquidistantOnTheOpticalAxis) { expectOnAxisJacobian(strongFisheyeCam(), 1.0); }

TEST(CameraJacobian, FovMatchesCentralDifferences) { expectJacobianMatchesNumeric(tumMonoFovCam(), 2.5, 8); }
TEST(CameraJacobian, FovOnTheOpticalAxis) {
  const CameraModel cam = tumMonoFovCam();
  expectOnAxisJacobian(cam, 2.0 * std::tan(0.5 * cam.d[0]) / cam.d[0]);
}

TEST(CameraScaled, HalfResolutionMapsPixelCentres) {
  // A 2x2 box pyramid level: pixel u at level 0 is (u + 0.5) / 2 - 0.5 at level 1.
  for (const CameraModel& cam : {kittiP0Cam(), eurocCam0(), tumviFisheyeCam()}) {
    const CameraModel half = cam.scaled(0.5);
    EXPECT_EQ(half.width, cam.width / 2);
    EXPECT_EQ(half.height, cam.height / 2);
    const Eigen::Vector3d p(0.3, -0.2, 1.5);
    Eigen::Vector2d uv0, uv1;
    ASSERT_TRUE(cam.project(p, &uv0));
    ASSERT_TRUE(half.project(p, &uv1));
    EXPECT_NEAR(uv1.x(), (uv0.x() + 0.5) * 0.5 - 0.5, 1e-9);
    EXPECT_NEAR(uv1.y(), (uv0.y() + 0.5) * 0.5 - 0.5, 1e-9);
    EXPECT_TRUE(half.validate().isOk()) << half.validate().message();
  }
}

TEST(CameraValidate, NamesTheFieldAtFault) {
  EXPECT_TRUE(eurocCam0().validate().isOk());
  struct Case {
    CameraModel cam;
    const char* names;  // what the message must contain
  };
  std::vector<Case> cases;
  const auto broken = [&](CameraModel cam, auto&& breakIt, const char* names) {
    breakIt(cam);
    cases.push_back({cam, names});
  };
  broken(
      eurocCam0(), [](CameraModel& c) { c.fx = -1.0; }, "fx");
  broken(
      eurocCam0(), [](CameraModel& c) { c.fy = 0.0; }, "fy");
  broken(
      eurocCam0(), [](CameraModel& c) { c.width = 0; }, "size");
  broken(
      eurocCam0(), [](CameraModel& c) { c.cy = 900.0; }, "cy");
  broken(
      eurocCam0(), [](CameraModel& c) { c.d[2] = std::nan(""); }, "distortion");
  for (double omega : {0.0, -0.5, M_PI, 4.0})
    broken(
        tumMonoFovCam(), [omega](CameraModel& c) { c.d[0] = omega; }, "omega");
  broken(
      tumMonoFovCam(), [](CameraModel& c) { c.d[1] = 0.1; }, "one coefficient");
  for (const Case& c : cases) {
    const Status s = c.cam.validate();
    EXPECT_EQ(s.code(), Errc::kInvalid) << c.names;
    EXPECT_NE(s.message().find(c.names), std::string::npos) << s.message();
  }
}

TEST(CameraModelName, KalibrNames) {
  const std::pair<DistortionModel, const char*> names[] = {{DistortionModel::kNone, "none"},
                                                           {DistortionModel::kRadTan, "radial-tangential"},
                                                           {DistortionModel::kEquidistant, "equidistant"},
                                                           {DistortionModel::kFov, "fov"}};
  for (const auto& [model, name] : names) EXPECT_STREQ(distortionModelName(model), name);
}

TEST(CameraHotPath, ProjectAndUnprojectAllocateNothing) {
  const CameraModel cams[] = {kittiP0Cam(), eurocCam0(), uzhVamrCam(), tumviFisheyeCam(), tumMonoFovCam()};
  double sum = 0.0;
  int ok = 0;
  testsupport::AllocWatch watch;
  for (const CameraModel& cam : cams) {
    for (int v = 0; v < cam.height; v += 7) {
      for (int u = 0; u < cam.width; u += 7) {
        Eigen::Vector3d f;
        if (!cam.unproject(Eigen::Vector2d(u, v), &f)) continue;
        Eigen::Vector2d uv;
        Eigen::Matrix<double, 2, 3> J;
        if (!cam.project(f, &uv, &J)) continue;
        sum += uv.x() + J(0, 0);
        ++ok;
      }
    }
  }
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_GT(ok, 10000);
  EXPECT_TRUE(std::isfinite(sum));
}

}  // namespace
}  // namespace flyvo
