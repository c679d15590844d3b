#include "flyvo/reloc/relocaliser.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "flyvo/reloc/relocaliser_params.h"
#include "guided_matcher.h"
#include "keyframe_store.h"
#include "query_frame.h"
#include "verifier.h"

namespace flyvo::reloc {
namespace {

Status rangeError(const char* key, const std::string& value, const char* rule) {
  return {Errc::kInvalid, std::string("relocaliser.") + key + " = " + value + ": " + rule};
}

std::string num(int v) { return std::to_string(v); }
std::string num(double v) { return std::to_string(v); }

}  // namespace

// The ORB fields are checked by OrbExtractorConfig::validate() in create().
Status RelocaliserConfig::validate() const { return config::check(*this, "relocaliser."); }

OrbExtractorConfig RelocaliserConfig::queryOrbConfig(const CameraModel& camera) const {
  OrbExtractorConfig oc;
  oc.max_features = query_features;
  oc.levels = orb_levels;
  oc.scale_factor = orb_scale_factor;
  oc.fast_threshold = orb_fast_threshold;
  oc.width = camera.width;
  oc.height = camera.height;
  return oc;
}

OrbExtractorConfig RelocaliserConfig::keyframeOrbConfig(const CameraModel& camera) const {
  OrbExtractorConfig oc = queryOrbConfig(camera);
  oc.max_features = descriptors_per_keyframe;
  oc.levels = keyframe_orb_levels;
  oc.scale_factor = keyframe_orb_scale_factor;
  oc.extra_min_level = keyframe_extra_min_level;
  return oc;
}

// The pieces, in the order they are built: each later one borrows the earlier ones.
struct Relocaliser::Impl {
  Impl(const RelocaliserConfig& c, const Vocabulary& v, const CameraModel& cam) : config(c), voc(v), camera(cam) {}

  Status addKeyframe(std::int64_t keyframe_id, const ImageView8& img, const SE3& T_w_c,
                     std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w);
  RelocResult relocalise(const ImageView8& img);

  RelocaliserConfig config;
  const Vocabulary& voc;
  CameraModel camera;
  std::unique_ptr<OrbExtractor> kf_orb;
  std::unique_ptr<OrbExtractor> query_orb;
  std::unique_ptr<KeyframeStore> store;
  std::unique_ptr<GuidedMatcher> matcher;
  std::unique_ptr<Verifier> verifier;
  std::int64_t last_evicted = -1;

  // addKeyframe scratch.
  OrbFeatures kf_feats;
  std::vector<Corner> kf_corners;
  std::vector<std::int32_t> kf_corner_point;  // corner -> index into the caller's points
  BowVector kf_bow;
  FeatureVector kf_points_fv;  // the map points' direct index, swapped into its slot

  // relocalise scratch, and the final inliers of the best accepted candidate.
  QueryFrame query;
  std::vector<QueryResult> candidates;
  std::vector<Eigen::Vector2d> best_uv;
  std::vector<Eigen::Vector3d> best_pw;
  int best_n = 0;
};

Relocaliser::Relocaliser(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Relocaliser::~Relocaliser() = default;

Relocaliser::StoreBytes Relocaliser::storeBytes(const RelocaliserConfig& config, int word_count) {
  return {KeyframeDatabase::bytes(KeyframeStore::databaseConfig(config, word_count)), KeyframeStore::bytes(config)};
}

Result<std::unique_ptr<Relocaliser>> Relocaliser::create(const RelocaliserConfig& config, const Vocabulary& vocabulary,
                                                         const CameraModel& camera) {
  if (Status s = config.validate(); !s) return s;
  if (vocabulary.empty()) return Status(Errc::kInvalid, "Relocaliser::create: the vocabulary is empty");
  if (config.direct_index_level > vocabulary.levels())
    return rangeError("direct_index_level", num(config.direct_index_level), "must not exceed the vocabulary's levels");
  if (Status s = camera.validate(); !s) return Status(s.code(), "Relocaliser::create: camera: " + s.message());

  auto r = std::make_unique<Impl>(config, vocabulary, camera);
  auto kf_orb = OrbExtractor::create(config.keyframeOrbConfig(camera));
  if (!kf_orb) return Status(kf_orb.status().code(), "Relocaliser::create: " + kf_orb.status().message());
  auto q_orb = OrbExtractor::create(config.queryOrbConfig(camera));
  if (!q_orb) return Status(q_orb.status().code(), "Relocaliser::create: " + q_orb.status().message());
  r->kf_orb = std::move(*kf_orb);
  r->query_orb = std::move(*q_orb);
  auto store = KeyframeStore::create(config, vocabulary.words());
  if (!store) return Status(store.status().code(), "Relocaliser::create: " + store.status().message());
  r->store = std::move(*store);
  // The pieces borrow the Impl's own copies of config and camera, which live as long as they do.
  r->matcher = std::make_unique<GuidedMatcher>(r->config, r->camera);
  r->verifier = std::make_unique<Verifier>(r->config, r->camera, *r->store, *r->matcher);

  const auto pts = static_cast<std::size_t>(config.max_points_per_keyframe);
  const auto qn = static_cast<std::size_t>(config.query_features);
  r->kf_feats.reserve(config.descriptors_per_keyframe);
  r->kf_corners.reserve(pts);
  r->kf_corner_point.reserve(pts);
  r->kf_bow.reserve(config.descriptors_per_keyframe);
  if (config.direct_index_level > 0) {
    r->kf_points_fv.reserve(config.max_points_per_keyframe);
    r->query.direct.reserve(config.query_features);
  }
  r->query.feats.reserve(config.query_features);
  r->query.bow.reserve(config.query_features);
  r->query.uv.resize(qn);
  r->query.norm.resize(qn);
  r->query.norm_ok.resize(qn);
  r->candidates.resize(static_cast<std::size_t>(config.top_k));
  r->best_uv.resize(qn);
  r->best_pw.resize(qn);
  return std::unique_ptr<Relocaliser>(new Relocaliser(std::move(r)));
}

const RelocaliserConfig& Relocaliser::config() const { return impl_->config; }
int Relocaliser::size() const { return impl_->store->live(); }
bool Relocaliser::contains(std::int64_t keyframe_id) const { return impl_->store->findSlot(keyframe_id) >= 0; }
std::int64_t Relocaliser::lastEvicted() const { return impl_->last_evicted; }

int Relocaliser::describedPoints(std::int64_t keyframe_id) const {
  const int s = impl_->store->findSlot(keyframe_id);
  return s < 0 ? 0 : impl_->store->slot(s).points;
}

std::span<const Eigen::Vector2d> Relocaliser::inlierPixels() const {
  return {impl_->best_uv.data(), static_cast<std::size_t>(impl_->best_n)};
}
std::span<const Eigen::Vector3d> Relocaliser::inlierPoints() const {
  return {impl_->best_pw.data(), static_cast<std::size_t>(impl_->best_n)};
}

void Relocaliser::removeKeyframe(std::int64_t keyframe_id) { impl_->store->remove(keyframe_id); }

void Relocaliser::clear() {
  impl_->store->clear();
  impl_->last_evicted = -1;
}

Status Relocaliser::addKeyframe(std::int64_t keyframe_id, const ImageView8& img, const SE3& T_w_c,
                                std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w) {
  return impl_->addKeyframe(keyframe_id, img, T_w_c, px, p_w);
}

RelocResult Relocaliser::relocalise(const ImageView8& img) { return impl_->relocalise(img); }

Status Relocaliser::Impl::addKeyframe(std::int64_t keyframe_id, const ImageView8& img, const SE3& T_w_c,
                                      std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w) {
  last_evicted = -1;
  // Built only on failure: the steady state must not allocate for messages.
  const auto who = [keyframe_id] { return "Relocaliser::addKeyframe: keyframe " + std::to_string(keyframe_id); };
  if (keyframe_id < 0) return {Errc::kInvalid, who() + ": ids must be >= 0"};
  if (store->findSlot(keyframe_id) >= 0) return {Errc::kInvalid, who() + " is already present"};
  if (img.empty()) return {Errc::kInvalid, who() + ": empty image"};
  if (img.width != camera.width || img.height != camera.height)
    return {Errc::kInvalid, who() + ": image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                ", the camera model is " + std::to_string(camera.width) + "x" +
                                std::to_string(camera.height)};
  if (px.size() != p_w.size())
    return {Errc::kInvalid,
            who() + ": " + std::to_string(px.size()) + " pixels but " + std::to_string(p_w.size()) + " world points"};
  if (px.empty()) return {Errc::kInvalid, who() + " has no map points"};

  // Only consistent points are described: a point behind the keyframe or far from its pixel
  // would feed PnP a wrong 2-D/3-D pair on every query that matches it.
  const SE3 T_c_w = T_w_c.inverse();
  const std::size_t n_in = std::min(px.size(), static_cast<std::size_t>(config.max_points_per_keyframe));
  const double tol2 = config.max_keyframe_reprojection_px * config.max_keyframe_reprojection_px;
  kf_corners.clear();
  kf_corner_point.clear();
  for (std::size_t i = 0; i < n_in; ++i) {
    Eigen::Vector2d uv;
    if (!camera.project(T_c_w * p_w[i], &uv)) continue;
    if ((uv - px[i].cast<double>()).squaredNorm() > tol2) continue;
    kf_corners.push_back(Corner{px[i].x(), px[i].y()});
    kf_corner_point.push_back(static_cast<std::int32_t>(i));
  }
  if (Status s = kf_orb->extract(img, kf_corners, &kf_feats); !s) return {s.code(), who() + ": " + s.message()};
  // The extractor puts the given corners first, in order.
  int described = 0;
  while (described < kf_feats.size() && kf_feats.features[static_cast<std::size_t>(described)].given_index >= 0)
    ++described;
  if (described < config.min_keyframe_points)
    return {Errc::kInvalid, who() + ": only " + std::to_string(described) + " of its " + std::to_string(px.size()) +
                                " map points could be described (" + std::to_string(kf_corners.size()) +
                                " reproject within " + num(config.max_keyframe_reprojection_px) +
                                " px; ORB needs 32 px from the border); min_keyframe_points = " +
                                std::to_string(config.min_keyframe_points)};
  // One descent of the tree per descriptor: the BoW vector of all of them, and the direct
  // index of the map points' (the first `described`).
  const bool direct = config.direct_index_level > 0;
  if (Status s = voc.transform(kf_feats.descriptors, &kf_bow, direct ? &kf_points_fv : nullptr,
                               direct ? config.direct_index_level : 2, described);
      !s)
    return {s.code(), who() + ": " + s.message()};

  const int slot = store->acquireSlot(&last_evicted);
  const std::size_t base = store->firstEntry(slot);
  for (int i = 0; i < described; ++i) {
    const auto fi = static_cast<std::size_t>(i);
    const auto point =
        static_cast<std::size_t>(kf_corner_point[static_cast<std::size_t>(kf_feats.features[fi].given_index)]);
    store->setPoint(base + fi, kf_feats.descriptors[fi], p_w[point]);
    if (config.refine_matches) store->storePatch(img, px[point], base + fi);
  }
  if (direct) store->swapDirectIndex(slot, &kf_points_fv);
  if (Status s = store->commit(slot, keyframe_id, T_w_c, described, kf_bow); !s)
    return {s.code(), who() + ": " + s.message()};
  return Status::ok();
}

RelocResult Relocaliser::Impl::relocalise(const ImageView8& img) {
  RelocResult result;
  best_n = 0;
  if (store->live() == 0) {
    result.reason = "empty database: no keyframes";
    return result;
  }
  if (img.empty()) {
    result.reason = "empty image";
    return result;
  }
  if (img.width != camera.width || img.height != camera.height) {
    result.reason = "image size differs from the camera model";
    return result;
  }
  if (!query_orb->extract(img, {}, &query.feats)) {
    result.reason = "ORB extraction failed";
    return result;
  }
  const int nq = query.feats.size();
  if (nq < config.min_matches) {
    result.reason = "too few ORB corners in the query image";
    return result;
  }
  for (int i = 0; i < nq; ++i) {
    const auto fi = static_cast<std::size_t>(i);
    query.uv[fi] = Eigen::Vector2d(query.feats.features[fi].x, query.feats.features[fi].y);
    Eigen::Vector3d f;
    const bool ok = camera.unproject(query.uv[fi], &f) && f.z() > 1e-9;
    query.norm_ok[fi] = ok ? 1 : 0;
    query.norm[fi] = ok ? Eigen::Vector2d(f.x() / f.z(), f.y() / f.z()) : Eigen::Vector2d::Zero();
  }
  const bool direct = config.direct_index_level > 0;
  if (!voc.transform(query.feats.descriptors, &query.bow, direct ? &query.direct : nullptr,
                     direct ? config.direct_index_level : 2)) {
    result.reason = "BoW transform failed";
    return result;
  }
  if (config.guided_keyframes > 0) matcher->buildGrid(query);
  QueryParams qp;
  qp.min_score = config.min_bow_score;
  const int nc = store->query(query.bow, qp, candidates);
  if (nc == 0) {
    result.reason = "no keyframe is similar enough to the query";
    return result;
  }

  int best_stage = 0;
  RelocResult attempt;
  for (int c = 0; c < nc; ++c) {
    const QueryResult& cand = candidates[static_cast<std::size_t>(c)];
    const int slot = store->findSlot(static_cast<std::int64_t>(cand.id));
    if (slot < 0) continue;  // cannot happen: the database mirrors the slots
    ++result.candidates;
    const int stage = verifier->verify(slot, static_cast<double>(cand.score), query, img, &attempt);
    // Successes compete on inliers; failures only provide the reason.
    const bool better =
        stage == kStageOk ? (best_stage < kStageOk || attempt.inliers > result.inliers) : stage > best_stage;
    if (better) {
      const int tried = result.candidates;
      result = attempt;
      result.candidates = tried;
      best_stage = stage;
      if (stage == kStageOk) {
        const auto uv = verifier->inlierPixels();
        const auto pw = verifier->inlierPoints();
        best_n = static_cast<int>(uv.size());
        std::copy(uv.begin(), uv.end(), best_uv.begin());
        std::copy(pw.begin(), pw.end(), best_pw.begin());
      }
    }
  }
  result.reason = stageReason(best_stage);
  result.success = best_stage == kStageOk;
  return result;
}

}  // namespace flyvo::reloc
