#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "euroc_camera.h"
#include "flyvo/camera/camera_model.h"
#include "flyvo/reloc/pnp.h"
#include "reloc_test_util.h"

namespace flyvo::reloc {
namespace {

double uniform(testing::Rng& rng, double lo, double hi) {
  return lo + (hi - lo) * static_cast<double>(rng.next() >> 11) * 0x1.0p-53;
}

struct Scene {
  std::vector<OrbDescriptor> map_desc;
  std::vector<Eigen::Vector3d> p_w;
  std::vector<OrbDescriptor> query_desc;
  std::vector<Eigen::Vector2d> uv;
  SE3 T_w_c;
  int true_matches = 0;
  int stolen = 0;  // map points an outlier matches more closely than the true feature does
};

// Map points on rough ground 3-6 m below a camera; the query sees most of them from a pose
// the map never saw, plus outliers: features matching a map point at a wrong pixel.
Scene makeScene(const CameraModel& cam, int n_points, int n_outliers, std::uint64_t seed) {
  testing::Rng rng{seed};
  Scene s;
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, -0.3, 1.0).normalized();
  s.T_w_c = SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, axis)), Eigen::Vector3d(0.7, -0.4, 0.3));
  while (static_cast<int>(s.p_w.size()) < n_points) {
    const Eigen::Vector2d uv(uniform(rng, 20, cam.width - 20), uniform(rng, 20, cam.height - 20));
    Eigen::Vector3d f;
    if (!cam.unproject(uv, &f)) continue;
    const double depth = uniform(rng, 3.0, 6.0);
    const Eigen::Vector3d p_c = f / f.z() * depth;
    s.p_w.push_back(s.T_w_c * p_c);
    s.map_desc.push_back(testing::randomDescriptor(rng));
    Eigen::Vector2d noisy = uv + Eigen::Vector2d(uniform(rng, -0.5, 0.5), uniform(rng, -0.5, 0.5));
    s.uv.push_back(noisy);
    s.query_desc.push_back(testing::flipBits(s.map_desc.back(), 10, rng));
    ++s.true_matches;
  }
  std::vector<bool> hit(static_cast<std::size_t>(n_points), false);
  for (int i = 0; i < n_outliers; ++i) {
    const int target = rng.below(n_points);
    if (!hit[static_cast<std::size_t>(target)]) ++s.stolen;
    hit[static_cast<std::size_t>(target)] = true;
    s.uv.emplace_back(uniform(rng, 20, cam.width - 20), uniform(rng, 20, cam.height - 20));
    s.query_desc.push_back(testing::flipBits(s.map_desc[static_cast<std::size_t>(target)], 6, rng));
  }
  return s;
}

// The relocaliser's first stage on one candidate: descriptor matches, their pixels
// unprojected to the z = 1 plane, PnP-RANSAC; success needs 20 matches and 15 inliers.
struct Verified {
  bool success = false;
  SE3 T_w_c;
  int matches = 0;
  int inliers = 0;
};

Verified verify(const Scene& s, const std::vector<OrbDescriptor>& map_desc, const std::vector<Eigen::Vector3d>& p_w,
                const CameraModel& cam, PnpSolver solver = PnpSolver::kAp3p) {
  Verified v;
  std::vector<std::pair<int, int>> matches(s.query_desc.size());
  const int n = matchDescriptors(PnpQuery{s.query_desc, s.uv}, PnpCandidate{map_desc, p_w}, 64, 0.8f, matches);
  v.matches = n;
  std::vector<Eigen::Vector3d> object;
  std::vector<Eigen::Vector2d> plane;
  for (int i = 0; i < n; ++i) {
    const auto [qi, ci] = matches[static_cast<std::size_t>(i)];
    Eigen::Vector3d f;
    if (!cam.unproject(s.uv[static_cast<std::size_t>(qi)], &f) || f.z() <= 1e-9) continue;
    object.push_back(p_w[static_cast<std::size_t>(ci)]);
    plane.emplace_back(f.x() / f.z(), f.y() / f.z());
  }
  if (static_cast<int>(object.size()) < 20) return v;
  PnpRansacConfig rc;
  rc.threshold_px = 3.0;
  rc.iterations = 300;
  rc.solver = solver;
  std::vector<int> inliers;
  PnpRansacResult r;
  EXPECT_TRUE(solvePnpRansac(object, plane, 0.5 * (cam.fx + cam.fy), rc, &inliers, &r));
  v.inliers = r.inliers;
  v.success = r.inliers >= 15 && r.pose_valid;
  if (v.success) v.T_w_c = r.T_c_w.inverse();
  return v;
}

TEST(PnpVerify, RecoversPoseWithOutliers) {
  const CameraModel cam = testsupport::eurocCam0();
  const Scene s = makeScene(cam, 150, 60, 5);
  const Verified r = verify(s, s.map_desc, s.p_w, cam);
  ASSERT_TRUE(r.success) << "matches " << r.matches << " inliers " << r.inliers;
  const SE3 err = s.T_w_c.inverse() * r.T_w_c;
  EXPECT_LT(err.translation().norm(), 0.02);
  EXPECT_LT(logSO3(err.unitQuaternion()).norm(), 0.2 * M_PI / 180.0);
  // The outliers (6-bit noise) are closer to their points than the true features (10-bit), so
  // one-to-one matching keeps the outlier for each targeted point and RANSAC rejects it: the
  // inliers are the untouched points, give or take the few the 0.5 px noise pushes out.
  ASSERT_GT(s.stolen, 30);
  EXPECT_GE(r.inliers, 150 - s.stolen - 5);
  EXPECT_LE(r.inliers, 150 - s.stolen);
  EXPECT_LE(r.matches, 150);
}

TEST(PnpVerify, P3pSolverToo) {
  const CameraModel cam = testsupport::eurocCam0();
  const Scene s = makeScene(cam, 100, 20, 6);
  const Verified r = verify(s, s.map_desc, s.p_w, cam, PnpSolver::kP3p);
  ASSERT_TRUE(r.success);
  EXPECT_LT((r.T_w_c.translation() - s.T_w_c.translation()).norm(), 0.02);
}

TEST(PnpVerify, UnrelatedCandidateFails) {
  const CameraModel cam = testsupport::eurocCam0();
  const Scene s = makeScene(cam, 150, 0, 7);
  const Scene other = makeScene(cam, 150, 0, 8);  // different descriptors and points
  Verified r = verify(s, other.map_desc, other.p_w, cam);
  EXPECT_FALSE(r.success);
  EXPECT_LT(r.matches, 20);
  // Right descriptors, scrambled geometry: matches pass, RANSAC does not.
  std::vector<Eigen::Vector3d> scrambled = s.p_w;
  testing::Rng rng{3};
  for (auto& p : scrambled) p = s.p_w[static_cast<std::size_t>(rng.below(150))];
  r = verify(s, s.map_desc, scrambled, cam);
  EXPECT_GE(r.matches, 100);
  EXPECT_FALSE(r.success) << "inliers " << r.inliers;
}

TEST(PnpVerify, MatchingWithAndWithoutDirectIndex) {
  const CameraModel cam = testsupport::eurocCam0();
  const Scene s = makeScene(cam, 300, 0, 9);
  std::vector<std::pair<int, int>> m(300);
  const int n = matchDescriptors(PnpQuery{s.query_desc, s.uv}, PnpCandidate{s.map_desc, s.p_w}, 64, 0.8f, m);
  EXPECT_EQ(n, 300);
  for (int i = 0; i < n; ++i) EXPECT_EQ(m[static_cast<std::size_t>(i)].first, m[static_cast<std::size_t>(i)].second);
  // With a direct index only features under the same level-1 node are compared: nearly all
  // true matches survive (10-bit noise rarely changes the top-level node) and none is wrong.
  const std::vector<std::uint32_t> offsets{0, 300};
  VocabularyTrainConfig vc;
  vc.k = 4;
  vc.levels = 3;
  auto voc = Vocabulary::train(s.map_desc, offsets, vc);
  ASSERT_TRUE(voc);
  BowVector bq(300), bm(300);
  FeatureVector fq(300), fm(300);
  ASSERT_TRUE(voc->transform(s.query_desc, &bq, &fq, 1));
  ASSERT_TRUE(voc->transform(s.map_desc, &bm, &fm, 1));
  const int nd = matchDescriptors(PnpQuery{s.query_desc, s.uv, &fq}, PnpCandidate{s.map_desc, s.p_w, &fm}, 64, 0.8f, m);
  EXPECT_GE(nd, 240);
  EXPECT_LE(nd, 300);
  for (int i = 0; i < nd; ++i) EXPECT_EQ(m[static_cast<std::size_t>(i)].first, m[static_cast<std::size_t>(i)].second);
}

TEST(PnpVerify, RejectsMismatchedInput) {
  const std::vector<Eigen::Vector3d> object(50, Eigen::Vector3d(0.0, 0.0, 4.0));
  const std::vector<Eigen::Vector2d> plane(10, Eigen::Vector2d::Zero());
  std::vector<int> inliers;
  PnpRansacResult r;
  Status st = solvePnpRansac(object, plane, 458.0, PnpRansacConfig{}, &inliers, &r);
  EXPECT_EQ(st.code(), Errc::kInvalid);
  EXPECT_NE(st.message().find("50 points and 10 plane points"), std::string::npos) << st.message();
  PnpRansacConfig bad;
  bad.confidence = 1.5;
  st = solvePnpRansac(object, std::vector<Eigen::Vector2d>(50, Eigen::Vector2d::Zero()), 458.0, bad, &inliers, &r);
  EXPECT_EQ(st.code(), Errc::kInvalid);
  EXPECT_NE(st.message().find("confidence"), std::string::npos);
  EXPECT_EQ(r.inliers, 0);
}

}  // namespace
}  // namespace flyvo::reloc
