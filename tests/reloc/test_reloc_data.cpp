// Place recognition with the shipped vocabulary (trained on synthetic terrain only) on real
// and rendered imagery.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "data.h"
#include "flyvo/reloc/keyframe_database.h"
#include "flyvo/synth/synth.h"
#include "reloc_data_util.h"

namespace flyvo::reloc {
namespace {

namespace fs = std::filesystem;
constexpr int kFeatures = 500;
// Calibrated on the runs recorded in the report (see there); the assertion that matters most
// is the margin between revisits and unmapped terrain, checked separately below.
constexpr float kUnmappedScoreLimit = 0.1f;

using testing::shippedVocabulary;

class Describer {
 public:
  Describer(int w, int h) : feats_(kFeatures) {
    auto e = OrbExtractor::create({.max_features = kFeatures, .width = w, .height = h});
    EXPECT_TRUE(e) << e.status().toString();
    if (e) ex_ = std::move(*e);
  }
  // ORB at extra corners only (no tracker corners here), then the BoW vector.
  bool describe(ImageView8 img, BowVector* bow) {
    if (!ex_ || !ex_->extract(img, {}, &feats_)) return false;
    return shippedVocabulary().transform(feats_.descriptors, bow).isOk();
  }

 private:
  std::unique_ptr<OrbExtractor> ex_;
  OrbFeatures feats_;
};

TEST(RelocData, ShippedVocabularyLoads) {
  const Vocabulary& v = shippedVocabulary();
  ASSERT_FALSE(v.empty());
  EXPECT_EQ(v.k(), 10);
  EXPECT_EQ(v.levels(), 5);
  EXPECT_GT(v.words(), 10000);
}

// EuRoC V1_01 loop pair 1: left_img_1 (query, t = 1403715288.31 s) must retrieve left_img_0
// (t = 1403715386.76 s, 98 s later) first among the sequence's other frames: the 95 frames of
// the excerpt and the other loop images.
TEST(RelocData, EurocLoopPair1RetrievesItsMatch) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  ASSERT_FALSE(shippedVocabulary().empty());
  const fs::path root = fs::path(testing::dataDir()) / "euroc_v1_01_easy_micro";
  const fs::path loop = root / "loop_closure_pairs";
  std::ifstream pairs(loop / "pairs.csv");
  ASSERT_TRUE(pairs) << (loop / "pairs.csv") << " missing: set FLYVO_DATA_DIR";
  struct Entry {
    fs::path path;
    std::int64_t t_ns;
    std::string role;
    int pair;
  };
  std::vector<Entry> loop_images;
  std::string line;
  while (std::getline(pairs, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    std::string name, t, role, pair;
    std::getline(ss, name, ',');
    std::getline(ss, t, ',');
    std::getline(ss, role, ',');
    std::getline(ss, pair, ',');
    loop_images.push_back({loop / name, std::stoll(t), role, std::stoi(pair)});
  }
  ASSERT_EQ(loop_images.size(), 4u);
  const auto query_it = std::find_if(loop_images.begin(), loop_images.end(),
                                     [](const Entry& e) { return e.pair == 1 && e.role == "query"; });
  const auto match_it = std::find_if(loop_images.begin(), loop_images.end(),
                                     [](const Entry& e) { return e.pair == 1 && e.role == "match"; });
  ASSERT_NE(query_it, loop_images.end());
  ASSERT_NE(match_it, loop_images.end());

  std::vector<Entry> db_images;
  for (const fs::directory_entry& e : fs::directory_iterator(root / "mav0" / "cam0" / "data")) {
    if (e.path().extension() == ".png") db_images.push_back({e.path(), std::stoll(e.path().stem().string()), "seq", 0});
  }
  ASSERT_EQ(db_images.size(), 95u);
  for (const Entry& e : loop_images)
    if (e.path != query_it->path) db_images.push_back(e);
  std::sort(db_images.begin(), db_images.end(), [](const Entry& a, const Entry& b) { return a.t_ns < b.t_ns; });

  KeyframeDatabaseConfig dc;
  dc.word_count = shippedVocabulary().words();
  dc.max_keyframes = 128;
  dc.max_postings = 128 * kFeatures;
  auto db = KeyframeDatabase::create(dc);
  ASSERT_TRUE(db) << db.status().toString();
  Describer describer(752, 480);
  BowVector bow(kFeatures);
  KeyframeId match_id = 0;
  for (std::size_t i = 0; i < db_images.size(); ++i) {
    const cv::Mat img = cv::imread(db_images[i].path.string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(img.empty()) << db_images[i].path;
    ASSERT_TRUE(describer.describe(testing::viewOf(img), &bow));
    ASSERT_TRUE((*db)->add(i, db_images[i].t_ns, bow));
    if (db_images[i].path == match_it->path) match_id = i;
  }
  const cv::Mat q = cv::imread(query_it->path.string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(q.empty());
  ASSERT_TRUE(describer.describe(testing::viewOf(q), &bow));
  std::array<QueryResult, 5> out{};
  const int n = (*db)->query(bow, QueryParams{}, out);
  ASSERT_GE(n, 2);
  for (int i = 0; i < n; ++i) {
    std::printf("  rank %d: %s score %.4f (%d words)\n", i + 1,
                db_images[out[static_cast<std::size_t>(i)].id].path.filename().c_str(),
                static_cast<double>(out[static_cast<std::size_t>(i)].score),
                out[static_cast<std::size_t>(i)].common_words);
  }
  EXPECT_EQ(out[0].id, match_id) << "top: " << db_images[out[0].id].path.filename();
  EXPECT_EQ(out[0].t_ns, match_it->t_ns);
}

// Terrain that was never mapped must not look like the mapped terrain: a database of one
// synthetic world (seed 7), queried with frames of other worlds (seeds 8 and 9), scores low
// for every query, while held-out frames of the mapped world score high on their neighbours.
TEST(RelocData, UnmappedTerrainScoresLow) {
  ASSERT_FALSE(shippedVocabulary().empty());
  // A smaller camera (half the EuRoC-like default) keeps rendering cheap in a unit test.
  const CameraModel cam = synth::defaultCamera().scaled(0.5);
  synth::TerrainConfig tc;
  tc.size_log2 = 11;  // 20.48 m tile
  tc.threads = 1;
  const synth::Scenario survey(synth::ScenarioKind::kSurvey);
  Describer describer(cam.width, cam.height);
  Image8 image(cam.width, cam.height);
  BowVector bow(kFeatures);

  auto renderBow = [&](synth::Renderer& r, double t_s) {
    const Status s = r.render(survey.T_w_c(t_s), synth::FrameParams{}, image.view());
    EXPECT_TRUE(s.isOk()) << s.toString();
    EXPECT_TRUE(describer.describe(image.view().asConst(), &bow));
  };

  tc.seed = 7;
  auto mapped = synth::Terrain::generate(tc);
  ASSERT_TRUE(mapped) << mapped.status().toString();
  auto mapped_r = synth::Renderer::create(**mapped, cam);
  ASSERT_TRUE(mapped_r) << mapped_r.status().toString();
  KeyframeDatabaseConfig dc;
  dc.word_count = shippedVocabulary().words();
  dc.max_keyframes = 64;
  dc.max_postings = 64 * kFeatures;
  auto db = KeyframeDatabase::create(dc);
  ASSERT_TRUE(db);
  // Keyframes every 0.5 s over the first 20 s of the survey.
  for (int i = 0; i < 40; ++i) {
    renderBow(**mapped_r, 0.5 * i);
    ASSERT_TRUE((*db)->add(static_cast<KeyframeId>(i), static_cast<std::int64_t>(i) * 500'000'000, bow));
  }
  std::array<QueryResult, 1> out{};
  float worst_revisit = 1.0f;
  int revisits_right = 0;
  for (int i = 0; i < 20; ++i) {
    const double t = 0.5 * (2 * i) + 0.25;  // between two keyframes
    renderBow(**mapped_r, t);
    ASSERT_EQ((*db)->query(bow, QueryParams{}, out), 1);
    worst_revisit = std::min(worst_revisit, out[0].score);
    // Right = the retrieved keyframe sees the same ground: its camera is within half the
    // image footprint of the query's (the survey's lanes overlap, so this need not be the
    // keyframe next in time). The terrain tile repeats every periodM(), so distances wrap.
    const Eigen::Vector3d q_w = survey.T_w_c(t).translation();
    const Eigen::Vector3d k_w = survey.T_w_c(0.5 * static_cast<double>(out[0].id)).translation();
    const double altitude = q_w.z() - (*mapped)->heightAt(q_w.x(), q_w.y());
    const double half_footprint = 0.5 * altitude * cam.height / cam.fy;  // the short side
    const double period = (*mapped)->periodM();
    const double apart =
        std::hypot(std::remainder(q_w.x() - k_w.x(), period), std::remainder(q_w.y() - k_w.y(), period));
    std::printf("  t %.2f s -> keyframe %llu (t %.1f s), %.2f m apart, half footprint %.2f m, score %.4f\n", t,
                static_cast<unsigned long long>(out[0].id), 0.5 * static_cast<double>(out[0].id), apart, half_footprint,
                static_cast<double>(out[0].score));
    revisits_right += apart < half_footprint;
  }
  float best_unmapped = 0.0f;
  int queries = 0;
  // Under qemu every fourth of the unmapped queries (2 x 25, 0.8 s apart over the same
  // flight): their renders were most of the test's 98 s there. A single high score still
  // fails it, against the same limits.
#if defined(FLYVO_UNDER_EMULATION)
  constexpr int kUnmappedQueryStride = 4;
#else
  constexpr int kUnmappedQueryStride = 1;
#endif
  for (std::uint64_t seed : {8u, 9u}) {
    tc.seed = seed;
    auto other = synth::Terrain::generate(tc);
    ASSERT_TRUE(other);
    auto other_r = synth::Renderer::create(**other, cam);
    ASSERT_TRUE(other_r);
    // 2 x 100 = 200 queries over the whole flight.
    for (int i = 0; i < 100; i += kUnmappedQueryStride, ++queries) {
      renderBow(**other_r, 0.2 * i);
      if ((*db)->query(bow, QueryParams{}, out) > 0) best_unmapped = std::max(best_unmapped, out[0].score);
    }
  }
  std::printf(
      "  revisits: %d/20 retrieve a keyframe over the same ground, worst score %.4f; "
      "unmapped terrain: best score %.4f over %d queries\n",
      revisits_right, static_cast<double>(worst_revisit), static_cast<double>(best_unmapped), queries);
  EXPECT_EQ(queries, 200 / kUnmappedQueryStride);
  EXPECT_EQ(revisits_right, 20);
  EXPECT_LT(best_unmapped, kUnmappedScoreLimit);
  EXPECT_GT(worst_revisit, 2.0f * best_unmapped);
}

}  // namespace
}  // namespace flyvo::reloc
