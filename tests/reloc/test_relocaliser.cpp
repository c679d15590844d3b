// The relocaliser on rendered terrain: kidnapped queries over mapped ground relocalise in the
// map's frame, never-mapped terrain never does, and bad input fails with a reason.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/reloc/relocaliser.h"
#include "frame_cache.h"
#include "reloc_data_util.h"
#include "reloc_map_util.h"

namespace flyvo::reloc {
namespace {

constexpr std::uint64_t kMappedSeed = 21;
constexpr std::uint64_t kUnmappedSeed = 22;
constexpr int kPointsPerKeyframe = 300;
constexpr int kKeyframes = 30;

using testing::shippedVocabulary;

double rotationErrorDeg(const SE3& a, const SE3& b) {
  return logSO3((a.inverse() * b).unitQuaternion()).norm() * 180.0 / M_PI;
}

// The map: keyframes every second over the first lap of `revisit` (0..29 s). The second lap
// (30..60 s) flies over the same ground again, at another altitude and attitude.
class RelocaliserMap : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    camera_ = testing::pinholeCamera();
    world_ = testing::World::make(kMappedSeed, camera_).release();
    ASSERT_NE(world_, nullptr);
    keyframes_ = new std::vector<testing::RenderedKeyframe>();
    std::vector<Image8> images(kKeyframes, Image8(camera_.width, camera_.height));
    std::vector<ImageT<float>> depths(kKeyframes, ImageT<float>(camera_.width, camera_.height));
    bool rendered = true;
    const auto render = [&] {
      for (int i = 0; i < kKeyframes; ++i) {
        ImageView8 v;
        rendered = rendered && world_->render(scenario().T_w_c(static_cast<double>(i)), &v, true);
        const auto k = static_cast<std::size_t>(i);
        std::copy(v.data, v.data + images[k].width() * images[k].height(), images[k].data());
        depths[k] = world_->depth();
      }
    };
#if defined(FLYVO_UNDER_EMULATION) || defined(FLYVO_SANITIZED)
    // Under qemu these renders take some 40 s in each of the three processes of this suite
    // (ctest runs every case in its own): they share one (tests/support/frame_cache.h).
    std::vector<testsupport::CacheBlock> blocks;
    testsupport::appendBlocks(&images, &blocks);
    testsupport::appendBlocks(&depths, &blocks);
    if (!testsupport::readOrRenderBlocks(FLYVO_TEST_WORK_DIR "/reloc_map_keyframes", blocks, render)) render();
#else
    render();
#endif
    ASSERT_TRUE(rendered);
    for (int i = 0; i < kKeyframes; ++i) {
      testing::RenderedKeyframe kf;
      const auto k = static_cast<std::size_t>(i);
      testing::World::liftKeyframe(camera_, static_cast<double>(i), scenario().T_w_c(static_cast<double>(i)), images[k],
                                   depths[k], kPointsPerKeyframe, &kf);
      keyframes_->push_back(std::move(kf));
    }
  }
  static void TearDownTestSuite() {
    delete keyframes_;
    delete world_;
  }
  static const synth::Scenario& scenario() {
    static const synth::Scenario s(synth::ScenarioKind::kRevisit);
    return s;
  }
  static std::unique_ptr<Relocaliser> buildRelocaliser(const RelocaliserConfig& c) {
    auto r = Relocaliser::create(c, shippedVocabulary(), camera_);
    EXPECT_TRUE(r) << r.status().toString();
    if (!r) return nullptr;
    for (std::size_t i = 0; i < keyframes_->size(); ++i) {
      const testing::RenderedKeyframe& kf = (*keyframes_)[i];
      const Status s = (*r)->addKeyframe(static_cast<std::int64_t>(i), kf.image.view(), kf.T_w_c, kf.px, kf.p_w);
      EXPECT_TRUE(s.isOk()) << s.toString();
    }
    return std::move(*r);
  }

  static inline CameraModel camera_;
  static inline testing::World* world_ = nullptr;
  static inline std::vector<testing::RenderedKeyframe>* keyframes_ = nullptr;
};

// 30 kidnaps into the second lap, each at a time between keyframes (t = 30.37 + i s): the
// query pose equals no keyframe's (0.4-0.9 m from the nearest, at another altitude and
// attitude, as the laps differ).
//
// Error bound. The map points are exact (rendered depth), so the error comes from the
// query's ORB corners alone: ~0.6 px RMS (coarser at higher octaves), 1 px being 1.5 cm on
// the ground at 7 m. Over N >= 30 inliers that averages down to millimetres, but a narrow
// camera over nearly flat ground trades tilt against sideways translation (both move the
// image alike; only the ~1.5 m relief tells them apart), which multiplies it several times:
// one to a few centimetres, and 0.1-0.4 deg of tilt (0.4 deg at 7 m is 5 cm). The issue's
// bound is twice the tracking ATE; the survey's is 0.030 m, so 6 cm at most, 2 cm on average.
TEST_F(RelocaliserMap, KidnappedQueriesRelocaliseInTheMapFrame) {
  auto reloc = buildRelocaliser(RelocaliserConfig{});
  ASSERT_NE(reloc, nullptr);
  ASSERT_EQ(reloc->size(), 30);
  constexpr int kTrials = 30;
  int ok = 0;
  double worst_pos_m = 0.0, worst_rot_deg = 0.0, sum_pos_m = 0.0;
  int min_inliers = 1 << 30;
  for (int i = 0; i < kTrials; ++i) {
    const double t = 30.37 + i;
    const SE3 T_w_c = scenario().T_w_c(t);
    ImageView8 img;
    ASSERT_TRUE(world_->render(T_w_c, &img));
    const RelocResult r = reloc->relocalise(img);
    // The nearest keyframe, to show the query is not a keyframe pose.
    double nearest_m = 1e9;
    for (const auto& kf : *keyframes_)
      nearest_m = std::min(nearest_m, (kf.T_w_c.translation() - T_w_c.translation()).norm());
    const double pos_m = (r.T_w_c.translation() - T_w_c.translation()).norm();
    const double rot_deg = rotationErrorDeg(r.T_w_c, T_w_c);
    std::printf(
        "  t %6.2f s  nearest kf %.2f m  %-4s kf %2lld  score %.3f  matches %3d  inliers %3d  rms %.2f px  "
        "err %.4f m %.3f deg  (%s)\n",
        t, nearest_m, r.success ? "ok" : "FAIL", static_cast<long long>(r.keyframe_id), r.bow_score, r.matches,
        r.inliers, r.rms_px, pos_m, rot_deg, r.reason);
    EXPECT_GT(nearest_m, 0.3);
    if (!r.success) continue;
    ++ok;
    worst_pos_m = std::max(worst_pos_m, pos_m);
    worst_rot_deg = std::max(worst_rot_deg, rot_deg);
    sum_pos_m += pos_m;
    min_inliers = std::min(min_inliers, r.inliers);
    EXPECT_STREQ(r.reason, "ok");
    EXPECT_LT(pos_m, 0.06) << "t " << t;
    EXPECT_LT(rot_deg, 0.5) << "t " << t;
  }
  const double mean_pos_m = ok > 0 ? sum_pos_m / ok : 0.0;
  std::printf("%d/%d relocalised, position error mean %.4f m max %.4f m, rotation max %.3f deg, fewest inliers %d\n",
              ok, kTrials, mean_pos_m, worst_pos_m, worst_rot_deg, min_inliers);
  EXPECT_GE(ok, 29) << "at least 95% of " << kTrials;  // 0.95 * 30 = 28.5
  EXPECT_LT(mean_pos_m, 0.02);
}

// Terrain that was never mapped (another seed) must never relocalise: 200 queries along the
// whole revisit flight against the 30-keyframe map. The same queries also go to a relocaliser
// whose first, putative stage is opened all the way (4 matches, 4 RANSAC inliers, no inlier
// ratio), so that chance poses do reach guided matching: the final tests (30 inliers and the
// RMS, without the ratio) alone must still refuse every one.
// Under qemu every fourth of those queries (50, 1.2 s apart along the same flight): a query
// (a render and two relocalisations) costs some 3 s there, and the 200 made this the longest
// test of the suite (688 s). Any false relocalisation still fails it, and the loose stage
// must still send some of the 50 through guided matching.
#if defined(FLYVO_UNDER_EMULATION)
constexpr int kUnmappedQueryStride = 4;
#else
constexpr int kUnmappedQueryStride = 1;
#endif
TEST_F(RelocaliserMap, UnmappedTerrainNeverRelocalises) {
  auto reloc = buildRelocaliser(RelocaliserConfig{});
  ASSERT_NE(reloc, nullptr);
  RelocaliserConfig loose;
  loose.min_matches = 4;
  loose.min_ransac_inliers = 4;
  loose.min_inlier_ratio = 0.0f;
  auto reloc_loose = buildRelocaliser(loose);
  ASSERT_NE(reloc_loose, nullptr);
  auto other = testing::World::make(kUnmappedSeed, camera_);
  ASSERT_NE(other, nullptr);
  int successes = 0, most_inliers = 0, most_matches = 0;
  int loose_successes = 0, loose_guided = 0, loose_most_inliers = 0;
  double best_score = 0.0;
  int queries = 0;
  for (int i = 0; i < 200; i += kUnmappedQueryStride) {
    ++queries;
    ImageView8 img;
    ASSERT_TRUE(other->render(scenario().T_w_c(0.3 * i), &img));
    const RelocResult r = reloc->relocalise(img);
    successes += r.success;
    most_inliers = std::max(most_inliers, r.inliers);
    most_matches = std::max(most_matches, r.matches);
    best_score = std::max(best_score, r.bow_score);
    if (r.success)
      std::printf("  FALSE relocalisation at t %.1f s: kf %lld, %d inliers\n", 0.3 * i,
                  static_cast<long long>(r.keyframe_id), r.inliers);
    const RelocResult l = reloc_loose->relocalise(img);
    loose_successes += l.success;
    // Failing after the RANSAC stage means the query went through guided matching.
    loose_guided += std::string(l.reason) == "too few inliers after refinement" ||
                    std::string(l.reason) == "reprojection RMS too high";
    loose_most_inliers = std::max(loose_most_inliers, l.inliers);
    if (l.success)
      std::printf("  FALSE relocalisation (loose first stage) at t %.1f s: kf %lld, %d inliers\n", 0.3 * i,
                  static_cast<long long>(l.keyframe_id), l.inliers);
  }
  std::printf(
      "unmapped terrain: %d/%d relocalised; most matches %d, most inliers %d (min_inliers %d), best BoW "
      "score %.3f\n",
      successes, queries, most_matches, most_inliers, RelocaliserConfig{}.min_inliers, best_score);
  std::printf("loose first stage: %d/%d relocalised, %d went through guided matching, most inliers %d\n",
              loose_successes, queries, loose_guided, loose_most_inliers);
  EXPECT_EQ(successes, 0);
  EXPECT_EQ(loose_successes, 0);
  EXPECT_GT(loose_guided, 0);  // else the loose relocaliser tested nothing the strict one did not
}

// After create(), what allocates per call (operator new; flyvo calls no malloc directly).
// addKeyframe() allocates nothing at all, from the very first call on and evictions included:
// the ORB extraction, the BoW transform and the database all run in buffers create() sized.
// relocalise() is reported: cv::solvePnPRansac allocates inside, per candidate.
TEST_F(RelocaliserMap, AddKeyframeAllocatesNothing) {
  RelocaliserConfig c;
  c.max_keyframes = 8;
  auto r = Relocaliser::create(c, shippedVocabulary(), camera_);
  ASSERT_TRUE(r) << r.status().toString();
  Relocaliser& reloc = **r;
  const OrbExtractorConfig oc = c.keyframeOrbConfig(camera_);
  auto orb = OrbExtractor::create(oc);
  ASSERT_TRUE(orb) << orb.status().toString();
  OrbFeatures feats(oc.max_features);
  std::vector<Corner> corners;
  corners.reserve(kPointsPerKeyframe);

  std::vector<std::uint64_t> query_allocs;
  for (std::size_t i = 0; i < 20; ++i) {  // 20 adds into 8 slots: evictions included
    const testing::RenderedKeyframe& kf = (*keyframes_)[i];
    testsupport::AllocWatch w;
    ASSERT_TRUE(reloc.addKeyframe(static_cast<std::int64_t>(i), kf.image.view(), kf.T_w_c, kf.px, kf.p_w));
    EXPECT_EQ(w.allocations(), 0u) << "keyframe " << i;
    corners.clear();
    for (const auto& p : kf.px) corners.push_back(Corner{p.x(), p.y()});
    testsupport::AllocWatch w_orb;
    ASSERT_TRUE((*orb)->extract(kf.image.view(), corners, &feats));
    EXPECT_EQ(w_orb.allocations(), 0u) << "keyframe " << i;
    // The same corners got described (those clear of ORB's border).
    const auto given = std::count_if(feats.features.begin(), feats.features.end(),
                                     [](const OrbFeature& f) { return f.given_index >= 0; });
    EXPECT_EQ(reloc.describedPoints(static_cast<std::int64_t>(i)), static_cast<int>(given));
    EXPECT_GT(given, 200);
  }
  EXPECT_EQ(reloc.size(), 8);
  EXPECT_EQ(reloc.lastEvicted(), 11);
  EXPECT_FALSE(reloc.contains(11));
  EXPECT_TRUE(reloc.contains(12));
  // On OpenCV's calling thread alone the counts are repeatable.
  const int cv_threads = cv::getNumThreads();
  cv::setNumThreads(0);
  for (int i = 0; i < 6; ++i) {
    const testing::RenderedKeyframe& kf = (*keyframes_)[static_cast<std::size_t>(14 + i)];
    testsupport::AllocWatch w;
    const RelocResult res = reloc.relocalise(kf.image.view());
    query_allocs.push_back(w.allocations());
    EXPECT_TRUE(res.success) << res.reason;
  }
  std::printf("operator new calls per relocalise:");
  for (auto a : query_allocs) std::printf(" %llu", static_cast<unsigned long long>(a));
  std::printf("\n");
  cv::setNumThreads(cv_threads);
}

// ---------------------------------------------------------------------------------------------
// Bad input and round trips (no rendering needed).

Image8 noiseImage(const CameraModel& cam, std::uint32_t seed) {
  Image8 img(cam.width, cam.height);
  std::uint32_t s = seed;
  for (int i = 0; i < cam.width * cam.height; ++i) {
    s = s * 1664525u + 1013904223u;
    img.data()[i] = static_cast<std::uint8_t>(s >> 24);
  }
  return img;
}

class RelocaliserInput : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(shippedVocabulary().empty());
    auto r = Relocaliser::create(RelocaliserConfig{}, shippedVocabulary(), cam_);
    ASSERT_TRUE(r) << r.status().toString();
    reloc_ = std::move(*r);
  }
  CameraModel cam_ = testing::pinholeCamera();
  std::unique_ptr<Relocaliser> reloc_;
};

TEST_F(RelocaliserInput, EmptyDatabaseFailsWithReason) {
  const Image8 img = noiseImage(cam_, 1);
  const RelocResult r = reloc_->relocalise(img.view());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.keyframe_id, -1);
  EXPECT_NE(std::string(r.reason).find("empty database"), std::string::npos) << r.reason;
}

// Keyframe points on a grid, lifted to a flat ground 5 m below an identity camera.
void gridPoints(const CameraModel& cam, int step, std::vector<Eigen::Vector2f>* px, std::vector<Eigen::Vector3d>* p_w) {
  for (int y = 40; y < cam.height - 40; y += step)
    for (int x = 40; x < cam.width - 40; x += step) {
      px->emplace_back(static_cast<float>(x), static_cast<float>(y));
      p_w->emplace_back((x - cam.cx) / cam.fx * 5.0, (y - cam.cy) / cam.fy * 5.0, 5.0);
    }
}

TEST_F(RelocaliserInput, TinyOrMismatchedImageFailsWithReason) {
  const Image8 kf_img = noiseImage(cam_, 2);
  std::vector<Eigen::Vector2f> px;
  std::vector<Eigen::Vector3d> p_w;
  gridPoints(cam_, 40, &px, &p_w);
  ASSERT_TRUE(reloc_->addKeyframe(0, kf_img.view(), SE3(), px, p_w));
  const Image8 tiny(16, 12);
  const RelocResult r = reloc_->relocalise(tiny.view());
  EXPECT_FALSE(r.success);
  EXPECT_NE(std::string(r.reason).find("image size"), std::string::npos) << r.reason;
  EXPECT_FALSE(reloc_->relocalise(ImageView8{}).success);
  EXPECT_STREQ(reloc_->relocalise(ImageView8{}).reason, "empty image");
  // A uniform image has no corners at all.
  Image8 flat(cam_.width, cam_.height);
  std::fill(flat.data(), flat.data() + cam_.width * cam_.height, std::uint8_t{90});
  const RelocResult f = reloc_->relocalise(flat.view().asConst());
  EXPECT_FALSE(f.success);
  EXPECT_NE(std::string(f.reason).find("too few ORB corners"), std::string::npos) << f.reason;
  // And a keyframe image of the wrong size is refused with both sizes named.
  const Status s = reloc_->addKeyframe(1, tiny.view(), SE3(), px, p_w);
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("16x12"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("752x480"), std::string::npos) << s.message();
}

TEST_F(RelocaliserInput, KeyframeWithoutUsablePointsIsRefused) {
  const Image8 img = noiseImage(cam_, 3);
  Status s = reloc_->addKeyframe(4, img.view(), SE3(), {}, {});
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("keyframe 4 has no map points"), std::string::npos) << s.message();

  std::vector<Eigen::Vector2f> px;
  std::vector<Eigen::Vector3d> p_w;
  gridPoints(cam_, 40, &px, &p_w);
  p_w.pop_back();
  s = reloc_->addKeyframe(4, img.view(), SE3(), px, p_w);
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("pixels but"), std::string::npos) << s.message();

  // Points within ORB's border cannot be described.
  px.clear();
  p_w.clear();
  for (int x = 0; x < cam_.width; x += 10) {
    px.emplace_back(static_cast<float>(x), 2.0f);
    p_w.emplace_back((x - cam_.cx) / cam_.fx * 5.0, (2.0 - cam_.cy) / cam_.fy * 5.0, 5.0);
  }
  s = reloc_->addKeyframe(4, img.view(), SE3(), px, p_w);
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("only 0 of its"), std::string::npos) << s.message();

  // World points that do not project to their pixels from the given pose are inconsistent.
  px.clear();
  p_w.clear();
  gridPoints(cam_, 40, &px, &p_w);
  for (auto& p : p_w) p.x() += 1.0;  // 1 m sideways at 5 m: ~90 px off
  s = reloc_->addKeyframe(4, img.view(), SE3(), px, p_w);
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("0 reproject within"), std::string::npos) << s.message();
  EXPECT_EQ(reloc_->size(), 0);

  EXPECT_EQ(reloc_->addKeyframe(-1, img.view(), SE3(), px, p_w).code(), Errc::kInvalid);
}

// Map points at the image's own strongest level-0 ORB corners away from the border (where a
// query of the same image finds corners again), on flat ground 5 m below an identity camera.
void cornerPoints(const CameraModel& cam, const Image8& img, std::vector<Eigen::Vector2f>* px,
                  std::vector<Eigen::Vector3d>* p_w) {
  OrbExtractorConfig oc;
  oc.max_features = 200;
  oc.levels = 1;
  oc.width = cam.width;
  oc.height = cam.height;
  auto orb = OrbExtractor::create(oc);
  ASSERT_TRUE(orb) << orb.status().toString();
  OrbFeatures feats(oc.max_features);
  ASSERT_TRUE((*orb)->extract(img.view(), {}, &feats));
  for (const OrbFeature& k : feats.features) {
    if (!cam.isInFrame(Eigen::Vector2d(k.x, k.y), 40.0)) continue;  // clear of ORB's border
    px->emplace_back(k.x, k.y);
    const Eigen::Vector2d uv(k.x, k.y);
    p_w->emplace_back((uv.x() - cam.cx) / cam.fx * 5.0, (uv.y() - cam.cy) / cam.fy * 5.0, 5.0);
  }
}

TEST_F(RelocaliserInput, AddRemoveClearRoundTrip) {
  std::vector<Eigen::Vector2f> px;
  std::vector<Eigen::Vector3d> p_w;
  const Image8 a = noiseImage(cam_, 4);
  cornerPoints(cam_, a, &px, &p_w);
  ASSERT_GE(px.size(), 150u);
  ASSERT_TRUE(reloc_->addKeyframe(7, a.view(), SE3(), px, p_w));
  EXPECT_EQ(reloc_->size(), 1);
  EXPECT_TRUE(reloc_->contains(7));
  EXPECT_EQ(reloc_->describedPoints(7), static_cast<int>(px.size()));
  // A duplicate id is refused and changes nothing.
  const Status dup = reloc_->addKeyframe(7, a.view(), SE3(), px, p_w);
  EXPECT_EQ(dup.code(), Errc::kInvalid);
  EXPECT_NE(dup.message().find("already present"), std::string::npos) << dup.message();
  EXPECT_EQ(reloc_->size(), 1);
  // The keyframe's own image relocalises onto it, at its pose.
  RelocResult r = reloc_->relocalise(a.view());
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_EQ(r.keyframe_id, 7);
  EXPECT_LT(r.T_w_c.translation().norm(), 0.01);
  reloc_->removeKeyframe(7);
  reloc_->removeKeyframe(12345);  // unknown: ignored
  EXPECT_EQ(reloc_->size(), 0);
  EXPECT_FALSE(reloc_->contains(7));
  EXPECT_FALSE(reloc_->relocalise(a.view()).success);
  // Re-adding after removal works, and clear() empties everything.
  ASSERT_TRUE(reloc_->addKeyframe(7, a.view(), SE3(), px, p_w));
  ASSERT_TRUE(reloc_->addKeyframe(8, noiseImage(cam_, 5).view().asConst(), SE3(), px, p_w));
  EXPECT_EQ(reloc_->size(), 2);
  reloc_->clear();
  EXPECT_EQ(reloc_->size(), 0);
  EXPECT_NE(std::string(reloc_->relocalise(a.view()).reason).find("empty database"), std::string::npos);
}

// The other matching paths: brute force (level 0) and a deeper direct index (level 2) than
// the default's.
TEST(RelocaliserMatching, KeyframeImageRelocalisesOntoItsPoseAtEveryLevel) {
  const CameraModel cam = testing::pinholeCamera();
  const Image8 img = noiseImage(cam, 6);
  std::vector<Eigen::Vector2f> px;
  std::vector<Eigen::Vector3d> p_w;
  cornerPoints(cam, img, &px, &p_w);
  const SE3 T_w_c(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(1, 2, 3));
  for (auto& p : p_w) p = T_w_c * p;
  for (int level : {0, 2}) {
    RelocaliserConfig c;
    c.direct_index_level = level;
    auto r = Relocaliser::create(c, shippedVocabulary(), cam);
    ASSERT_TRUE(r) << r.status().toString();
    ASSERT_TRUE((*r)->addKeyframe(3, img.view(), T_w_c, px, p_w));
    const RelocResult res = (*r)->relocalise(img.view());
    ASSERT_TRUE(res.success) << "level " << level << ": " << res.reason;
    EXPECT_EQ(res.keyframe_id, 3);
    EXPECT_LT((res.T_w_c.translation() - T_w_c.translation()).norm(), 0.01) << "level " << level;
  }
}

// The photometric refinement on a distorted (radtan) camera, the raw image the tracker hands
// the relocaliser when it does not resample: kidnapped second-lap queries against first-lap
// keyframes (every 2 s), relocalised with and without refine_matches. The inliers' pixels are
// compared with the projections of their (exact) map points at the query's true pose. ORB's
// corners sit on the integer grid of eight octaves, ~1 px off; aligned from the map's own
// patches they come to a fraction of that, and the pose follows. Under qemu (where the
// unmapped-terrain test strides its queries) 4 queries instead of 12.
constexpr int kRefineQueries = kUnmappedQueryStride == 1 ? 12 : 4;
TEST(RelocaliserRefine, AlignedInliersLieCloserToTheTrueProjectionsOnARadTanCamera) {
  const CameraModel cam = synth::defaultCamera();
  ASSERT_NE(cam.distortion, DistortionModel::kNone);
  auto world = testing::World::make(kMappedSeed, cam);
  ASSERT_NE(world, nullptr);
  const synth::Scenario scenario(synth::ScenarioKind::kRevisit);
  RelocaliserConfig with, without;
  without.refine_matches = false;
  auto r_with = Relocaliser::create(with, shippedVocabulary(), cam);
  auto r_without = Relocaliser::create(without, shippedVocabulary(), cam);
  ASSERT_TRUE(r_with && r_without);
  for (int i = 0; i < 15; ++i) {
    const double t = 2.0 * i;
    testing::RenderedKeyframe kf;
    ASSERT_TRUE(world->keyframe(t, scenario.T_w_c(t), kPointsPerKeyframe, &kf));
    ASSERT_TRUE((*r_with)->addKeyframe(i, kf.image.view().asConst(), kf.T_w_c, kf.px, kf.p_w));
    ASSERT_TRUE((*r_without)->addKeyframe(i, kf.image.view().asConst(), kf.T_w_c, kf.px, kf.p_w));
  }
  struct Tally {
    int ok = 0;
    double sum2 = 0.0;  // squared pixel errors at the true pose, over all inliers
    int n = 0;
    double sum_pos_m = 0.0;
  };
  Tally tally[2];
  Relocaliser* relocs[2] = {r_without->get(), r_with->get()};
  for (int q = 0; q < kRefineQueries; ++q) {
    const double t = 30.37 + 30.0 * q / kRefineQueries;
    const SE3 T_w_c = scenario.T_w_c(t);
    const SE3 T_c_w = T_w_c.inverse();
    ImageView8 img;
    ASSERT_TRUE(world->render(T_w_c, &img));
    for (int k = 0; k < 2; ++k) {
      const RelocResult r = relocs[k]->relocalise(img);
      double sum2 = 0.0;
      const auto uv = relocs[k]->inlierPixels();
      const auto pw = relocs[k]->inlierPoints();
      for (std::size_t i = 0; r.success && i < uv.size(); ++i) {
        Eigen::Vector2d truth;
        ASSERT_TRUE(cam.project(T_c_w * pw[i], &truth));
        sum2 += (uv[i] - truth).squaredNorm();
      }
      const double pos_m = (r.T_w_c.translation() - T_w_c.translation()).norm();
      std::printf("  t %6.2f s  %-9s %-4s inliers %3d  rms %.2f px  at the true pose %.2f px  err %.4f m\n", t,
                  k == 1 ? "refined" : "ORB", r.success ? "ok" : "FAIL", r.inliers, r.rms_px,
                  uv.empty() || !r.success ? 0.0 : std::sqrt(sum2 / static_cast<double>(uv.size())), pos_m);
      if (!r.success) continue;
      Tally& tl = tally[k];
      ++tl.ok;
      tl.sum2 += sum2;
      tl.n += static_cast<int>(uv.size());
      tl.sum_pos_m += pos_m;
    }
  }
  double rms[2], mean_pos[2];
  for (int k = 0; k < 2; ++k) {
    rms[k] = tally[k].n > 0 ? std::sqrt(tally[k].sum2 / tally[k].n) : 0.0;
    mean_pos[k] = tally[k].ok > 0 ? tally[k].sum_pos_m / tally[k].ok : 0.0;
    std::printf("%s: %d/%d relocalised, inliers %.2f px RMS from the true projections, position error mean %.4f m\n",
                k == 1 ? "refined" : "ORB", tally[k].ok, kRefineQueries, rms[k], mean_pos[k]);
  }
  ASSERT_GT(tally[0].ok, 0);
  EXPECT_GE(tally[1].ok, tally[0].ok);
  EXPECT_LT(rms[1], 0.5 * rms[0]);
  EXPECT_LT(mean_pos[1], mean_pos[0]);
}

TEST(RelocaliserCreate, BadConfigCameraOrVocabularyIsNamed) {
  const CameraModel cam = testing::pinholeCamera();
  RelocaliserConfig c;
  c.min_ransac_inliers = c.min_matches + 1;
  auto r = Relocaliser::create(c, shippedVocabulary(), cam);
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("relocaliser.min_ransac_inliers"), std::string::npos) << r.status().message();
  c = RelocaliserConfig{};
  c.min_inliers = c.min_ransac_inliers - 1;  // the final test may not be looser than the first
  r = Relocaliser::create(c, shippedVocabulary(), cam);
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("relocaliser.min_inliers"), std::string::npos) << r.status().message();
  c = RelocaliserConfig{};
  c.refine_max_move_px = 0.0;
  r = Relocaliser::create(c, shippedVocabulary(), cam);
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("relocaliser.refine_max_move_px"), std::string::npos) << r.status().message();
  c = RelocaliserConfig{};
  c.guided_radius_px = 0.0;
  r = Relocaliser::create(c, shippedVocabulary(), cam);
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("relocaliser.guided_radius_px"), std::string::npos) << r.status().message();

  CameraModel tiny = cam;
  tiny.width = 40;
  tiny.height = 30;
  tiny.cx = 20;
  tiny.cy = 15;
  r = Relocaliser::create(RelocaliserConfig{}, shippedVocabulary(), tiny);
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("40x30"), std::string::npos) << r.status().message();

  const Vocabulary empty;
  r = Relocaliser::create(RelocaliserConfig{}, empty, cam);
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("vocabulary is empty"), std::string::npos) << r.status().message();
}

}  // namespace
}  // namespace flyvo::reloc
