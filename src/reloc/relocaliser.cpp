#include "flyvo/reloc/relocaliser.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "flyvo/frontend/feature_align.h"
#include "flyvo/reloc/relocaliser_params.h"
#include "flyvo/vision/camera_f.h"
#include "flyvo/vision/patch.h"

namespace flyvo::reloc {
namespace {

// How far a candidate's verification got; the highest stage over all candidates gives the
// failure reason, since it says most about what went wrong.
enum Stage : int {
  kStageMatches = 1,
  kStageRansac,
  kStageRatio,
  kStageRefine,
  kStageRefinedInliers,
  kStageRms,
  kStageOk,
};

const char* stageReason(int stage) {
  switch (stage) {
    case kStageMatches: return "too few descriptor matches with any candidate keyframe";
    case kStageRansac: return "PnP-RANSAC found too few inliers";
    case kStageRatio: return "inlier ratio too low";
    case kStageRefine: return "pose refinement failed";
    case kStageRefinedInliers: return "too few inliers after refinement";
    case kStageRms: return "reprojection RMS too high";
    case kStageOk: return "ok";
    default: return "no candidate verified";
  }
}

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

Relocaliser::Relocaliser(const RelocaliserConfig& config, const Vocabulary& vocabulary, const CameraModel& camera)
    : config_(config), voc_(vocabulary), camera_(camera) {}
Relocaliser::~Relocaliser() = default;

Result<std::unique_ptr<Relocaliser>> Relocaliser::create(const RelocaliserConfig& config,
                                                         const Vocabulary& vocabulary, const CameraModel& camera) {
  if (Status s = config.validate(); !s) return s;
  if (vocabulary.empty()) return Status(Errc::kInvalid, "Relocaliser::create: the vocabulary is empty");
  if (config.direct_index_level > vocabulary.levels())
    return rangeError("direct_index_level", num(config.direct_index_level),
                      "must not exceed the vocabulary's levels");
  if (Status s = camera.validate(); !s) return Status(s.code(), "Relocaliser::create: camera: " + s.message());

  std::unique_ptr<Relocaliser> r(new Relocaliser(config, vocabulary, camera));
  auto kf_orb = OrbExtractor::create(config.keyframeOrbConfig(camera));
  if (!kf_orb) return Status(kf_orb.status().code(), "Relocaliser::create: " + kf_orb.status().message());
  auto q_orb = OrbExtractor::create(config.queryOrbConfig(camera));
  if (!q_orb) return Status(q_orb.status().code(), "Relocaliser::create: " + q_orb.status().message());
  r->kf_orb_ = std::move(*kf_orb);
  r->query_orb_ = std::move(*q_orb);

  // Every BoW vector has at most descriptors_per_keyframe words, so these postings can never
  // run out before the slots do; kReject makes any disagreement with our own slots an error
  // instead of a silent eviction.
  KeyframeDatabaseConfig dc;
  dc.word_count = vocabulary.words();
  dc.max_keyframes = config.max_keyframes;
  dc.max_postings = config.max_keyframes * config.descriptors_per_keyframe;
  dc.eviction = EvictionPolicy::kReject;
  auto db = KeyframeDatabase::create(dc);
  if (!db) return Status(db.status().code(), "Relocaliser::create: " + db.status().message());
  r->db_ = std::move(*db);

  const auto kfs = static_cast<std::size_t>(config.max_keyframes);
  const auto pts = static_cast<std::size_t>(config.max_points_per_keyframe);
  const auto qn = static_cast<std::size_t>(config.query_features);
  r->slots_.resize(kfs);
  r->kf_desc_.resize(kfs * pts);
  r->kf_p_w_.resize(kfs * pts);
  if (config.refine_matches) {
    r->kf_patch_.resize(kfs * pts * static_cast<std::size_t>(kPatchStore * kPatchStore));
    r->kf_patch_px_.resize(kfs * pts);
  }
  if (config.direct_index_level > 0) {
    r->kf_direct_.reserve(kfs);
    for (std::size_t i = 0; i < kfs; ++i) r->kf_direct_.emplace_back(config.max_points_per_keyframe);
    r->q_direct_.reserve(config.query_features);
  }
  r->kf_feats_.reserve(config.descriptors_per_keyframe);
  r->kf_corners_.reserve(pts);
  r->kf_corner_point_.reserve(pts);
  r->kf_bow_.reserve(config.descriptors_per_keyframe);
  if (config.direct_index_level > 0) r->kf_points_fv_.reserve(config.max_points_per_keyframe);
  r->evicted_.resize(1);
  r->q_feats_.reserve(config.query_features);
  r->q_bow_.reserve(config.query_features);
  r->q_uv_.resize(qn);
  r->q_norm_.resize(qn);
  r->q_norm_ok_.resize(qn);
  r->candidates_.resize(static_cast<std::size_t>(config.top_k));
  r->matches_.resize(qn);
  r->pnp_object_.resize(qn);
  r->pnp_image_.resize(qn);
  r->pnp_uv_.resize(qn);
  r->pnp_entry_.resize(qn);
  r->pnp_inliers_.reserve(qn);
  r->refine_object_.resize(qn);
  r->refine_image_.resize(qn);
  r->refine_uv_.resize(qn);
  r->attempt_uv_.resize(qn);
  r->attempt_pw_.resize(qn);
  r->best_uv_.resize(qn);
  r->best_pw_.resize(qn);
  r->grid_cols_ = (camera.width + kGridCellPx - 1) / kGridCellPx;
  r->grid_rows_ = (camera.height + kGridCellPx - 1) / kGridCellPx;
  r->grid_start_.resize(static_cast<std::size_t>(r->grid_cols_ * r->grid_rows_ + 1));
  r->grid_items_.resize(qn);
  r->near_.reserve(kfs);
  r->guided_dist_.resize(qn);
  r->guided_pw_.resize(qn);
  r->guided_entry_.resize(qn);
  return r;
}

int Relocaliser::findSlot(std::int64_t id) const {
  if (id < 0) return -1;
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].id == id) return static_cast<int>(i);
  return -1;
}

int Relocaliser::describedPoints(std::int64_t keyframe_id) const {
  const int s = findSlot(keyframe_id);
  return s < 0 ? 0 : slots_[static_cast<std::size_t>(s)].points;
}

void Relocaliser::releaseSlot(int slot) {
  Slot& s = slots_[static_cast<std::size_t>(slot)];
  (void)db_->remove(static_cast<KeyframeId>(s.id));
  s = Slot{};
  --live_;
}

void Relocaliser::removeKeyframe(std::int64_t keyframe_id) {
  const int s = findSlot(keyframe_id);
  if (s >= 0) releaseSlot(s);
}

void Relocaliser::clear() {
  for (Slot& s : slots_) s = Slot{};
  db_->clear();
  live_ = 0;
  last_evicted_ = -1;
}

Status Relocaliser::addKeyframe(std::int64_t keyframe_id, const ImageView8& img, const SE3& T_w_c,
                                std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w) {
  last_evicted_ = -1;
  // Built only on failure: the steady state must not allocate for messages.
  const auto who = [keyframe_id] { return "Relocaliser::addKeyframe: keyframe " + std::to_string(keyframe_id); };
  if (keyframe_id < 0) return {Errc::kInvalid, who() + ": ids must be >= 0"};
  if (findSlot(keyframe_id) >= 0) return {Errc::kInvalid, who() + " is already present"};
  if (img.empty()) return {Errc::kInvalid, who() + ": empty image"};
  if (img.width != camera_.width || img.height != camera_.height)
    return {Errc::kInvalid, who() + ": image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                ", the camera model is " + std::to_string(camera_.width) + "x" +
                                std::to_string(camera_.height)};
  if (px.size() != p_w.size())
    return {Errc::kInvalid, who() + ": " + std::to_string(px.size()) + " pixels but " + std::to_string(p_w.size()) +
                                " world points"};
  if (px.empty()) return {Errc::kInvalid, who() + " has no map points"};

  // Only consistent points are described: a point behind the keyframe or far from its pixel
  // would feed PnP a wrong 2-D/3-D pair on every query that matches it.
  const SE3 T_c_w = T_w_c.inverse();
  const std::size_t n_in = std::min(px.size(), static_cast<std::size_t>(config_.max_points_per_keyframe));
  const double tol2 = config_.max_keyframe_reprojection_px * config_.max_keyframe_reprojection_px;
  kf_corners_.clear();
  kf_corner_point_.clear();
  for (std::size_t i = 0; i < n_in; ++i) {
    Eigen::Vector2d uv;
    if (!camera_.project(T_c_w * p_w[i], &uv)) continue;
    if ((uv - px[i].cast<double>()).squaredNorm() > tol2) continue;
    kf_corners_.push_back(Corner{px[i].x(), px[i].y()});
    kf_corner_point_.push_back(static_cast<std::int32_t>(i));
  }
  if (Status s = kf_orb_->extract(img, kf_corners_, &kf_feats_); !s) return {s.code(), who() + ": " + s.message()};
  // The extractor puts the given corners first, in order.
  int described = 0;
  while (described < kf_feats_.size() && kf_feats_.features[static_cast<std::size_t>(described)].given_index >= 0)
    ++described;
  if (described < config_.min_keyframe_points)
    return {Errc::kInvalid, who() + ": only " + std::to_string(described) + " of its " + std::to_string(px.size()) +
                                " map points could be described (" + std::to_string(kf_corners_.size()) +
                                " reproject within " + num(config_.max_keyframe_reprojection_px) +
                                " px; ORB needs 32 px from the border); min_keyframe_points = " +
                                std::to_string(config_.min_keyframe_points)};
  // One descent of the tree per descriptor: the BoW vector of all of them, and the direct
  // index of the map points' (the first `described`).
  const bool direct = config_.direct_index_level > 0;
  if (Status s = voc_.transform(kf_feats_.descriptors, &kf_bow_, direct ? &kf_points_fv_ : nullptr,
                                direct ? config_.direct_index_level : 2, described);
      !s)
    return {s.code(), who() + ": " + s.message()};

  int slot = -1;
  for (std::size_t i = 0; i < slots_.size() && slot < 0; ++i)
    if (slots_[i].id < 0) slot = static_cast<int>(i);
  if (slot < 0) {
    int oldest = 0;
    for (std::size_t i = 1; i < slots_.size(); ++i)
      if (slots_[i].sequence < slots_[static_cast<std::size_t>(oldest)].sequence) oldest = static_cast<int>(i);
    last_evicted_ = slots_[static_cast<std::size_t>(oldest)].id;
    releaseSlot(oldest);
    slot = oldest;
  }
  const std::size_t base = static_cast<std::size_t>(slot) * static_cast<std::size_t>(config_.max_points_per_keyframe);
  for (int i = 0; i < described; ++i) {
    const auto fi = static_cast<std::size_t>(i);
    const auto corner = static_cast<std::size_t>(kf_feats_.features[fi].given_index);
    kf_desc_[base + fi] = kf_feats_.descriptors[fi];
    kf_p_w_[base + fi] = p_w[static_cast<std::size_t>(kf_corner_point_[corner])];
    if (config_.refine_matches) storePatch(img, px[static_cast<std::size_t>(kf_corner_point_[corner])], base + fi);
  }
  if (direct) std::swap(kf_direct_[static_cast<std::size_t>(slot)], kf_points_fv_);  // swaps buffers, no copy
  if (Status s = db_->add(static_cast<KeyframeId>(keyframe_id), static_cast<std::int64_t>(next_sequence_), kf_bow_);
      !s)
    return {s.code(), who() + ": " + s.message()};
  Slot& sl = slots_[static_cast<std::size_t>(slot)];
  sl.id = keyframe_id;
  sl.sequence = next_sequence_++;
  sl.T_w_c = T_w_c;
  sl.points = described;
  ++live_;
  return Status::ok();
}

RelocResult Relocaliser::relocalise(const ImageView8& img) {
  RelocResult result;
  best_n_ = 0;
  if (live_ == 0) {
    result.reason = "empty database: no keyframes";
    return result;
  }
  if (img.empty()) {
    result.reason = "empty image";
    return result;
  }
  if (img.width != camera_.width || img.height != camera_.height) {
    result.reason = "image size differs from the camera model";
    return result;
  }
  if (!query_orb_->extract(img, {}, &q_feats_)) {
    result.reason = "ORB extraction failed";
    return result;
  }
  const int nq = q_feats_.size();
  if (nq < config_.min_matches) {
    result.reason = "too few ORB corners in the query image";
    return result;
  }
  for (int i = 0; i < nq; ++i) {
    const auto fi = static_cast<std::size_t>(i);
    q_uv_[fi] = Eigen::Vector2d(q_feats_.features[fi].x, q_feats_.features[fi].y);
    Eigen::Vector3d f;
    const bool ok = camera_.unproject(q_uv_[fi], &f) && f.z() > 1e-9;
    q_norm_ok_[fi] = ok ? 1 : 0;
    q_norm_[fi] = ok ? Eigen::Vector2d(f.x() / f.z(), f.y() / f.z()) : Eigen::Vector2d::Zero();
  }
  const bool direct = config_.direct_index_level > 0;
  if (!voc_.transform(q_feats_.descriptors, &q_bow_, direct ? &q_direct_ : nullptr,
                      direct ? config_.direct_index_level : 2)) {
    result.reason = "BoW transform failed";
    return result;
  }
  if (config_.guided_keyframes > 0) buildQueryGrid(nq);
  QueryParams qp;
  qp.min_score = config_.min_bow_score;
  const int nc = db_->query(q_bow_, qp, candidates_);
  if (nc == 0) {
    result.reason = "no keyframe is similar enough to the query";
    return result;
  }

  int best_stage = 0;
  RelocResult attempt;
  for (int c = 0; c < nc; ++c) {
    const QueryResult& cand = candidates_[static_cast<std::size_t>(c)];
    const int slot = findSlot(static_cast<std::int64_t>(cand.id));
    if (slot < 0) continue;  // cannot happen: the database mirrors the slots
    ++result.candidates;
    const int stage = verify(slot, static_cast<double>(cand.score), img, &attempt);
    // Successes compete on inliers; failures only provide the reason.
    const bool better = stage == kStageOk ? (best_stage < kStageOk || attempt.inliers > result.inliers)
                                          : stage > best_stage;
    if (better) {
      const int tried = result.candidates;
      result = attempt;
      result.candidates = tried;
      best_stage = stage;
      if (stage == kStageOk) {
        best_n_ = attempt_n_;
        std::copy_n(attempt_uv_.begin(), attempt_n_, best_uv_.begin());
        std::copy_n(attempt_pw_.begin(), attempt_n_, best_pw_.begin());
      }
    }
  }
  result.reason = stageReason(best_stage);
  result.success = best_stage == kStageOk;
  return result;
}

int Relocaliser::verify(int slot, double bow_score, const ImageView8& img, RelocResult* out) {
  const Slot& kf = slots_[static_cast<std::size_t>(slot)];
  *out = RelocResult{};
  out->keyframe_id = kf.id;
  out->bow_score = bow_score;
  const std::size_t base = static_cast<std::size_t>(slot) * static_cast<std::size_t>(config_.max_points_per_keyframe);
  const auto np = static_cast<std::size_t>(kf.points);
  const auto nq = static_cast<std::size_t>(q_feats_.size());
  const bool direct = config_.direct_index_level > 0;
  const PnpQuery query{std::span<const OrbDescriptor>(q_feats_.descriptors.data(), nq),
                       std::span<const Eigen::Vector2d>(q_uv_.data(), nq), direct ? &q_direct_ : nullptr};
  const PnpCandidate candidate{std::span<const OrbDescriptor>(kf_desc_.data() + base, np),
                               std::span<const Eigen::Vector3d>(kf_p_w_.data() + base, np),
                               direct ? &kf_direct_[static_cast<std::size_t>(slot)] : nullptr};
  const int n_matches = matchDescriptors(query, candidate, config_.max_hamming, config_.ratio_test,
                                         std::span<std::pair<int, int>>(matches_.data(), nq));
  int m = 0;
  for (int i = 0; i < n_matches; ++i) {
    const auto [qi, ci] = matches_[static_cast<std::size_t>(i)];
    if (q_norm_ok_[static_cast<std::size_t>(qi)] == 0) continue;
    pnp_object_[static_cast<std::size_t>(m)] = kf_p_w_[base + static_cast<std::size_t>(ci)];
    pnp_image_[static_cast<std::size_t>(m)] = q_norm_[static_cast<std::size_t>(qi)];
    pnp_uv_[static_cast<std::size_t>(m)] = q_uv_[static_cast<std::size_t>(qi)];
    pnp_entry_[static_cast<std::size_t>(m)] = static_cast<std::int32_t>(base + static_cast<std::size_t>(ci));
    ++m;
  }
  out->matches = m;
  if (m < config_.min_matches) return kStageMatches;

  // PnP on the z = 1 plane with an identity K, so any distortion model works; thresholds
  // scale by the focal length. Eigen's Vector3d/Vector2d are packed doubles, the layout of
  // CV_64FC3/CV_64FC2, so OpenCV reads our buffers in place.
  const double focal = 0.5 * (camera_.fx + camera_.fy);
  const cv::Matx33d K = cv::Matx33d::eye();
  const cv::Mat object(m, 1, CV_64FC3, pnp_object_.data());
  const cv::Mat image(m, 1, CV_64FC2, pnp_image_.data());
  cv::Vec3d rvec, tvec;
  pnp_inliers_.clear();
  const int flags = config_.solver == PnpSolver::kAp3p ? cv::SOLVEPNP_AP3P : cv::SOLVEPNP_P3P;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false, config_.ransac_iterations,
                            static_cast<float>(config_.ransac_px / focal), config_.ransac_confidence, pnp_inliers_,
                            flags);
  } catch (const cv::Exception&) {
    ok = false;  // degenerate sample sets make OpenCV throw: a failed verification, not an error
  }
  const int n_ransac = ok ? static_cast<int>(pnp_inliers_.size()) : 0;
  out->inliers = n_ransac;
  if (n_ransac < config_.min_ransac_inliers) return kStageRansac;
  if (static_cast<float>(n_ransac) < config_.min_inlier_ratio * static_cast<float>(m)) return kStageRatio;

  for (int i = 0; i < n_ransac; ++i) {
    const auto k = static_cast<std::size_t>(pnp_inliers_[static_cast<std::size_t>(i)]);
    refine_object_[static_cast<std::size_t>(i)] = pnp_object_[k];
    refine_image_[static_cast<std::size_t>(i)] = pnp_image_[k];
    refine_uv_[static_cast<std::size_t>(i)] = pnp_uv_[k];
  }
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d R_c_w;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R_c_w(r, c) = R(r, c);
  if (!R_c_w.allFinite()) return kStageRefine;
  SE3 T_c_w(Eigen::Quaterniond(R_c_w).normalized(), Eigen::Vector3d(tvec[0], tvec[1], tvec[2]));
  if (!refinePose(n_ransac, &T_c_w)) return kStageRefine;

  if (config_.guided_keyframes > 0) {
    // The first pose rests on one keyframe's few matches; the neighbours' points projected
    // with it give several times more, and two rounds of refinement (a loose gate first, for
    // a first pose still off by a few pixels) settle the pose on them.
    m = guidedMatches(T_c_w, slot);
    out->matches = m;
    for (const double gate : {2.0 * config_.ransac_px, config_.ransac_px}) {
      const int n = selectWithin(m, T_c_w, gate);
      if (n < config_.min_ransac_inliers) {
        out->inliers = n;
        return kStageRefinedInliers;
      }
      if (!refinePose(n, &T_c_w)) return kStageRefine;
    }
  }

  // The putative matches stay the inlier ratio's denominator: the refinement only keeps or
  // drops matches and must not make a weak candidate look better supported.
  const int putative = m;
  if (config_.refine_matches) {
    // Too few aligned (a view turned or scaled past what the stored patches allow) leaves the
    // ORB corners to the acceptance, as without refinement. The pose is already within a
    // pixel, so Gauss-Newton in pixels finishes it (and, unlike OpenCV's refinement, allocates
    // nothing). pnp_image_ is not read past this point.
    const int n = alignMatches(img, m, T_c_w);
    if (n >= config_.min_inliers) {
      refineInPixels(n, &T_c_w);
      std::copy_n(refine_object_.begin(), n, pnp_object_.begin());
      std::copy_n(refine_uv_.begin(), n, pnp_uv_.begin());
      m = n;
    }
  }

  // Final inliers and RMS in pixels over all putative matches, against the refined pose.
  const double thr2 = config_.ransac_px * config_.ransac_px;
  int inliers = 0;
  double sum2 = 0.0;
  for (int i = 0; i < m; ++i) {
    Eigen::Vector2d uv;
    if (!camera_.project(T_c_w * pnp_object_[static_cast<std::size_t>(i)], &uv)) continue;
    const double e2 = (uv - pnp_uv_[static_cast<std::size_t>(i)]).squaredNorm();
    if (e2 > thr2) continue;
    attempt_uv_[static_cast<std::size_t>(inliers)] = pnp_uv_[static_cast<std::size_t>(i)];
    attempt_pw_[static_cast<std::size_t>(inliers)] = pnp_object_[static_cast<std::size_t>(i)];
    ++inliers;
    sum2 += e2;
  }
  attempt_n_ = inliers;
  out->inliers = inliers;
  out->rms_px = inliers > 0 ? std::sqrt(sum2 / inliers) : 0.0;
  out->T_w_c = T_c_w.inverse();
  if (inliers < config_.min_inliers) return kStageRefinedInliers;
  if (static_cast<float>(inliers) < config_.min_inlier_ratio * static_cast<float>(putative)) return kStageRatio;
  if (out->rms_px > config_.max_rms_px) return kStageRms;
  out->success = true;
  out->reason = "ok";
  return kStageOk;
}

bool Relocaliser::refinePose(int n, SE3* T_c_w) {
  const Eigen::Matrix3d R0 = T_c_w->rotationMatrix();
  cv::Matx33d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = R0(r, c);
  cv::Vec3d rvec;
  cv::Rodrigues(R, rvec);
  const Eigen::Vector3d t0 = T_c_w->translation();
  cv::Vec3d tvec(t0.x(), t0.y(), t0.z());
  try {
    cv::solvePnPRefineLM(cv::Mat(n, 1, CV_64FC3, refine_object_.data()), cv::Mat(n, 1, CV_64FC2, refine_image_.data()),
                         cv::Matx33d::eye(), cv::noArray(), rvec, tvec);
  } catch (const cv::Exception&) {
    return false;
  }
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d R_c_w;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R_c_w(r, c) = R(r, c);
  const Eigen::Vector3d t(tvec[0], tvec[1], tvec[2]);
  if (!R_c_w.allFinite() || !t.allFinite()) return false;
  *T_c_w = SE3(Eigen::Quaterniond(R_c_w).normalized(), t);
  // The corners' noise is isotropic in pixels of the image ORB ran on. On a pinhole camera the
  // z = 1 plane is those pixels scaled, so the fit above is already least squares in pixels;
  // on a distorted raw image the plane stretches the rim's pixels (up to ~2x for the survey's
  // radtan inside the pinhole field) and gives the rim's noisier corners the centre's weight:
  // on KidnapOdometry's raw path two of the relocalised poses were 1.03 and 0.67 cm off, 0.49
  // and 0.56 cm fitted in pixels.
  if (camera_.distortion != DistortionModel::kNone) refineInPixels(n, T_c_w);
  return true;
}

void Relocaliser::refineInPixels(int n, SE3* T_c_w) const {
  const auto cost = [&](const SE3& T, Eigen::Matrix<double, 6, 6>* H, Eigen::Matrix<double, 6, 1>* b) {
    double c = 0.0;
    if (H != nullptr) {
      H->setZero();
      b->setZero();
    }
    for (int i = 0; i < n; ++i) {
      const auto fi = static_cast<std::size_t>(i);
      const Eigen::Vector3d p_c = T * refine_object_[fi];
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J_pi;
      if (!camera_.project(p_c, &uv, H != nullptr ? &J_pi : nullptr)) return std::numeric_limits<double>::infinity();
      const Eigen::Vector2d e = refine_uv_[fi] - uv;
      c += e.squaredNorm();
      if (H == nullptr) continue;
      Eigen::Matrix<double, 3, 6> J_p;
      J_p.leftCols<3>().setIdentity();
      J_p.rightCols<3>() = -hat(p_c);
      const Eigen::Matrix<double, 2, 6> J = J_pi * J_p;
      H->noalias() += J.transpose() * J;
      b->noalias() += J.transpose() * e;
    }
    return c;
  };
  SE3 T = *T_c_w;
  Eigen::Matrix<double, 6, 6> H;
  Eigen::Matrix<double, 6, 1> b;
  double c = cost(T, &H, &b);
  for (int it = 0; it < 5 && std::isfinite(c); ++it) {
    const Eigen::Matrix<double, 6, 1> xi = H.ldlt().solve(b);
    if (!xi.allFinite()) break;
    const SE3 T_new = SE3::exp(xi) * T;
    const double c_new = cost(T_new, nullptr, nullptr);
    if (!(c_new < c)) break;
    T = T_new;
    c = cost(T, &H, &b);
    if (xi.norm() < 1e-10) break;
  }
  *T_c_w = T;
}

int Relocaliser::selectWithin(int m, const SE3& T_c_w, double thr_px) {
  const double thr2 = thr_px * thr_px;
  int n = 0;
  for (int i = 0; i < m; ++i) {
    const auto fi = static_cast<std::size_t>(i);
    Eigen::Vector2d uv;
    if (!camera_.project(T_c_w * pnp_object_[fi], &uv) || (uv - pnp_uv_[fi]).squaredNorm() > thr2) continue;
    refine_object_[static_cast<std::size_t>(n)] = pnp_object_[fi];
    refine_image_[static_cast<std::size_t>(n)] = pnp_image_[fi];
    refine_uv_[static_cast<std::size_t>(n)] = pnp_uv_[fi];
    ++n;
  }
  return n;
}

void Relocaliser::buildQueryGrid(int nq) {
  std::fill(grid_start_.begin(), grid_start_.end(), 0);
  const auto cellOf = [this](const Eigen::Vector2d& uv) {
    const int cx = std::clamp(static_cast<int>(uv.x()) / kGridCellPx, 0, grid_cols_ - 1);
    const int cy = std::clamp(static_cast<int>(uv.y()) / kGridCellPx, 0, grid_rows_ - 1);
    return static_cast<std::size_t>(cy * grid_cols_ + cx);
  };
  for (int i = 0; i < nq; ++i) ++grid_start_[cellOf(q_uv_[static_cast<std::size_t>(i)]) + 1];
  for (std::size_t c = 1; c < grid_start_.size(); ++c) grid_start_[c] += grid_start_[c - 1];
  // Fill back to front, so each cell's range ends where the next one starts.
  for (int i = nq - 1; i >= 0; --i) {
    const std::size_t c = cellOf(q_uv_[static_cast<std::size_t>(i)]);
    grid_items_[static_cast<std::size_t>(--grid_start_[c + 1])] = i;
  }
  // grid_start_[c + 1] now holds the start of cell c; shift so cell c spans [start[c], start[c+1]).
  for (std::size_t c = 0; c + 1 < grid_start_.size(); ++c) grid_start_[c] = grid_start_[c + 1];
  grid_start_.back() = nq;
}

int Relocaliser::guidedMatches(const SE3& T_c_w, int candidate_slot) {
  const Eigen::Vector3d center = T_c_w.inverse().translation();
  near_.clear();
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    if (slots_[i].id < 0 || static_cast<int>(i) == candidate_slot) continue;
    near_.emplace_back((slots_[i].T_w_c.translation() - center).squaredNorm(), static_cast<int>(i));
  }
  const std::size_t n_near = std::min(near_.size(), static_cast<std::size_t>(config_.guided_keyframes - 1));
  std::partial_sort(near_.begin(), near_.begin() + static_cast<std::ptrdiff_t>(n_near), near_.end());
  near_.resize(n_near);
  near_.emplace_back(0.0, candidate_slot);

  const int nq = q_feats_.size();
  std::fill_n(guided_dist_.begin(), nq, std::numeric_limits<int>::max());
  const double r = config_.guided_radius_px;
  const double r2 = r * r;
  const auto stride = static_cast<std::size_t>(config_.max_points_per_keyframe);
  for (const auto& [d2, s] : near_) {
    const auto base = static_cast<std::size_t>(s) * stride;
    const int np = slots_[static_cast<std::size_t>(s)].points;
    for (int j = 0; j < np; ++j) {
      const Eigen::Vector3d& p_w = kf_p_w_[base + static_cast<std::size_t>(j)];
      Eigen::Vector2d uv;
      if (!camera_.project(T_c_w * p_w, &uv)) continue;
      const int x0 = std::max(0, static_cast<int>((uv.x() - r) / kGridCellPx));
      const int x1 = std::min(grid_cols_ - 1, static_cast<int>((uv.x() + r) / kGridCellPx));
      const int y0 = std::max(0, static_cast<int>((uv.y() - r) / kGridCellPx));
      const int y1 = std::min(grid_rows_ - 1, static_cast<int>((uv.y() + r) / kGridCellPx));
      const OrbDescriptor& desc = kf_desc_[base + static_cast<std::size_t>(j)];
      int best = std::numeric_limits<int>::max(), second = best, best_q = -1;
      for (int cy = y0; cy <= y1; ++cy) {
        for (int cx = x0; cx <= x1; ++cx) {
          const auto cell = static_cast<std::size_t>(cy * grid_cols_ + cx);
          for (std::int32_t k = grid_start_[cell]; k < grid_start_[cell + 1]; ++k) {
            const auto q = static_cast<std::size_t>(grid_items_[static_cast<std::size_t>(k)]);
            if (q_norm_ok_[q] == 0 || (q_uv_[q] - uv).squaredNorm() > r2) continue;
            const int d = hammingDistance(desc, q_feats_.descriptors[q]);
            if (d < best) {
              second = best;
              best = d;
              best_q = static_cast<int>(q);
            } else if (d < second) {
              second = d;
            }
          }
        }
      }
      if (best_q < 0 || best > config_.guided_max_hamming) continue;
      if (second != std::numeric_limits<int>::max() &&
          !(static_cast<float>(best) < config_.guided_ratio * static_cast<float>(second)))
        continue;
      // One map point per query corner: the same point seen from several keyframes lands on
      // the same corner, and only its closest description counts.
      const auto q = static_cast<std::size_t>(best_q);
      if (best < guided_dist_[q]) {
        guided_dist_[q] = best;
        guided_pw_[q] = p_w;
        guided_entry_[q] = static_cast<std::int32_t>(base + static_cast<std::size_t>(j));
      }
    }
  }
  int m = 0;
  for (int i = 0; i < nq; ++i) {
    const auto q = static_cast<std::size_t>(i);
    if (guided_dist_[q] == std::numeric_limits<int>::max()) continue;
    const auto k = static_cast<std::size_t>(m++);
    pnp_object_[k] = guided_pw_[q];
    pnp_image_[k] = q_norm_[q];
    pnp_uv_[k] = q_uv_[q];
    pnp_entry_[k] = guided_entry_[q];
  }
  return m;
}

void Relocaliser::storePatch(const ImageView8& img, const Eigen::Vector2f& px, std::size_t entry) {
  // Whole pixels around the point, its sub-pixel position kept beside them: the warp at query
  // time then interpolates the keyframe's pixels once, not a resampled copy of them.
  constexpr int kHalf = kPatchStore / 2 - 1;
  const int x0 = static_cast<int>(std::floor(px.x())) - kHalf;
  const int y0 = static_cast<int>(std::floor(px.y())) - kHalf;
  Eigen::Vector2f& at = kf_patch_px_[entry];
  if (x0 < 0 || y0 < 0 || x0 + kPatchStore > img.width || y0 + kPatchStore > img.height) {
    at = Eigen::Vector2f(-1.0f, -1.0f);
    return;
  }
  std::uint8_t* dst = kf_patch_.data() + entry * static_cast<std::size_t>(kPatchStore * kPatchStore);
  for (int r = 0; r < kPatchStore; ++r)
    std::copy_n(img.data + (y0 + r) * img.stride + x0, kPatchStore, dst + r * kPatchStore);
  at = Eigen::Vector2f(px.x() - static_cast<float>(x0), px.y() - static_cast<float>(y0));
}

int Relocaliser::alignMatches(const ImageView8& img, int m, const SE3& T_c_w) {
  // The feature alignment's patch and photometric limits (frontend::ReprojectorConfig).
  constexpr int kPatch = 8;
  constexpr float kMaxAlignRms = 40.0f;
  constexpr float kMinGain = 0.5f, kMaxGain = 2.0f;
  const double gate2 = config_.ransac_px * config_.ransac_px;
  const double move2 = config_.refine_max_move_px * config_.refine_max_move_px;
  const auto stride = static_cast<std::size_t>(config_.max_points_per_keyframe);
  const auto patch_bytes = static_cast<std::size_t>(kPatchStore * kPatchStore);
  const frontend::Align2DConfig align;
  int n = 0;
  for (int i = 0; i < m; ++i) {
    const auto fi = static_cast<std::size_t>(i);
    const Eigen::Vector3d p_c = T_c_w * pnp_object_[fi];
    Eigen::Vector2d uv;
    if (!camera_.project(p_c, &uv) || (uv - pnp_uv_[fi]).squaredNorm() > gate2) continue;
    const auto entry = static_cast<std::size_t>(pnp_entry_[fi]);
    const Eigen::Vector2f& at = kf_patch_px_[entry];
    if (at.x() < 0.0f) continue;
    const SE3& T_w_ref = slots_[entry / stride].T_w_c;
    Eigen::Matrix2d A_cur_ref;
    if (!vision::affineWarpCamera(camera_, T_w_ref.inverse() * pnp_object_[fi], T_c_w * T_w_ref, &A_cur_ref) ||
        !(std::abs(A_cur_ref.determinant()) > 1e-3))
      continue;
    const ImageView8 stored{kf_patch_.data() + entry * patch_bytes, kPatchStore, kPatchStore, kPatchStore};
    float ref[(kPatch + 2) * (kPatch + 2)];
    if (!vision::warpAffinePatch(stored, A_cur_ref.inverse().cast<float>(), at, kPatch + 2, ref)) continue;
    Eigen::Vector2f px = uv.cast<float>();
    const frontend::Align2DResult r = frontend::align2D(img, ref, kPatch, align, &px);
    if (!r.converged || r.rms > kMaxAlignRms || r.gain < kMinGain || r.gain > kMaxGain) continue;
    const Eigen::Vector2d px_d = px.cast<double>();
    if ((px_d - uv).squaredNorm() > move2) continue;
    const auto k = static_cast<std::size_t>(n++);
    refine_object_[k] = pnp_object_[fi];
    refine_uv_[k] = px_d;
  }
  return n;
}

}  // namespace flyvo::reloc
