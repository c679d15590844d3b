#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "euroc_camera.h"
#include "flyvo/reloc/pnp_verify.h"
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

TEST(PnpVerify, RecoversPoseWithOutliers) {
  const CameraModel cam = testsupport::eurocCam0();
  const Scene s = makeScene(cam, 150, 60, 5);
  PnpVerifyResult r;
  ASSERT_TRUE(verifyPnp(PnpQuery{s.query_desc, s.uv}, PnpCandidate{s.map_desc, s.p_w}, cam, PnpVerifyConfig{}, &r));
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
  PnpVerifyConfig c;
  c.solver = PnpSolver::kP3p;
  PnpVerifyResult r;
  ASSERT_TRUE(verifyPnp(PnpQuery{s.query_desc, s.uv}, PnpCandidate{s.map_desc, s.p_w}, cam, c, &r));
  ASSERT_TRUE(r.success);
  EXPECT_LT((r.T_w_c.translation() - s.T_w_c.translation()).norm(), 0.02);
}

TEST(PnpVerify, UnrelatedCandidateFails) {
  const CameraModel cam = testsupport::eurocCam0();
  const Scene s = makeScene(cam, 150, 0, 7);
  const Scene other = makeScene(cam, 150, 0, 8);  // different descriptors and points
  PnpVerifyResult r;
  ASSERT_TRUE(verifyPnp(PnpQuery{s.query_desc, s.uv}, PnpCandidate{other.map_desc, other.p_w}, cam,
                        PnpVerifyConfig{}, &r));
  EXPECT_FALSE(r.success);
  EXPECT_LT(r.matches, 20);
  // Right descriptors, scrambled geometry: matches pass, RANSAC does not.
  std::vector<Eigen::Vector3d> scrambled = s.p_w;
  testing::Rng rng{3};
  for (auto& p : scrambled) p = s.p_w[static_cast<std::size_t>(rng.below(150))];
  ASSERT_TRUE(verifyPnp(PnpQuery{s.query_desc, s.uv}, PnpCandidate{s.map_desc, scrambled}, cam, PnpVerifyConfig{}, &r));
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
  const CameraModel cam = testsupport::eurocCam0();
  const Scene s = makeScene(cam, 50, 0, 10);
  PnpVerifyResult r;
  std::vector<Eigen::Vector2d> short_uv(s.uv.begin(), s.uv.begin() + 10);
  Status st = verifyPnp(PnpQuery{s.query_desc, short_uv}, PnpCandidate{s.map_desc, s.p_w}, cam, PnpVerifyConfig{}, &r);
  EXPECT_EQ(st.code(), Errc::kInvalid);
  EXPECT_NE(st.message().find("50 descriptors and 10 pixels"), std::string::npos) << st.message();
  PnpVerifyConfig bad;
  bad.ratio = 1.5f;
  st = verifyPnp(PnpQuery{s.query_desc, s.uv}, PnpCandidate{s.map_desc, s.p_w}, cam, bad, &r);
  EXPECT_EQ(st.code(), Errc::kInvalid);
  EXPECT_NE(st.message().find("ratio"), std::string::npos);
}

}  // namespace
}  // namespace flyvo::reloc
