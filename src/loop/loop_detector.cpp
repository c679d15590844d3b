#include "flyvo/loop/loop_detector.h"

#include <algorithm>
#include <vector>

#include "flyvo/loop/loop_params.h"
#include "flyvo/reloc/keyframe_database.h"
#include "flyvo/reloc/orb.h"
#include "loop_store.h"
#include "sim3_verify.h"

namespace flyvo::loop {

Status LoopDetectorConfig::validate() const { return config::check(*this, "loop_closure."); }

namespace {

// An island found by earlier keyframes, and how many keyframes in a row found it.
struct ConsistencyGroup {
  std::int64_t t_first_ns = 0;
  std::int64_t t_last_ns = 0;
  int count = 0;
};

}  // namespace

struct LoopDetector::Impl {
  Impl(const LoopDetectorConfig& c, const reloc::Vocabulary& v, const CameraModel& cam)
      : config(c),
        voc(v),
        camera(cam),
        store(c.max_keyframes, c.max_points_per_keyframe),
        verifier(config, camera, store) {}

  LoopResult add(std::int64_t id, std::int64_t t_ns, const ImageView8& img, const SE3& T_w_c,
                 std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w, const PositionPrior& prior);
  int describe(const ImageView8& img, const SE3& T_w_c, std::span<const Eigen::Vector2f> px,
               std::span<const Eigen::Vector3d> p_w, int slot, double* median_depth);
  // The newest keyframe id the database may return for a keyframe at t_ns, -1 if none.
  std::int64_t searchableUpTo(std::int64_t t_ns) const;
  int islands(float reference, std::int64_t max_id, const PositionPrior& prior);
  int updateConsistency(int n_islands);  // fills verify_ with the islands to verify
  void search(float reference, std::int64_t max_id, const PositionPrior& prior, int slot, const SE3& T_w_c,
              LoopResult* out);

  LoopDetectorConfig config;
  const reloc::Vocabulary& voc;
  CameraModel camera;
  LoopStore store;
  Sim3Verifier verifier;
  std::unique_ptr<reloc::OrbExtractor> orb;
  std::unique_ptr<reloc::KeyframeDatabase> db;
  LoopDetectorStats stats;

  // Scratch, sized in create().
  reloc::OrbFeatures feats;
  std::vector<reloc::Corner> corners;
  std::vector<int> corner_point;
  std::vector<double> depths;
  reloc::BowVector bow, prev_bow;
  std::vector<reloc::Island> found;
  std::vector<ConsistencyGroup> groups, next_groups;
  int n_groups = 0;
  std::vector<int> verify_;                         // indices into found
  std::vector<std::int64_t> history_id, history_t;  // the newest keyframes, a ring
  int history_head = 0, history_n = 0;
};

LoopDetector::LoopDetector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LoopDetector::~LoopDetector() = default;
const LoopDetectorConfig& LoopDetector::config() const { return impl_->config; }
const LoopDetectorStats& LoopDetector::stats() const { return impl_->stats; }
int LoopDetector::size() const { return impl_->store.live(); }

Result<std::unique_ptr<LoopDetector>> LoopDetector::create(const LoopDetectorConfig& config,
                                                           const reloc::Vocabulary& vocabulary,
                                                           const CameraModel& camera) {
  if (Status s = config.validate(); !s) return s;
  if (vocabulary.empty()) return Status(Errc::kInvalid, "LoopDetector::create: the vocabulary is empty");
  if (Status s = camera.validate(); !s) return Status(s.code(), "LoopDetector::create: camera: " + s.message());
  reloc::OrbExtractorConfig oc;
  oc.max_features = config.descriptors_per_keyframe;
  oc.levels = config.orb_levels;
  oc.scale_factor = config.orb_scale_factor;
  oc.fast_threshold = config.orb_fast_threshold;
  oc.extra_min_level = config.orb_extra_min_level;
  oc.width = camera.width;
  oc.height = camera.height;
  auto orb = reloc::OrbExtractor::create(oc);
  if (!orb) return Status(orb.status().code(), "LoopDetector::create: " + orb.status().message());
  reloc::KeyframeDatabaseConfig dc;
  dc.word_count = vocabulary.words();
  dc.max_keyframes = config.max_keyframes;
  dc.max_postings = config.max_keyframes * config.descriptors_per_keyframe;
  dc.eviction = reloc::EvictionPolicy::kReject;  // the store evicts, and removes from the database
  auto db = reloc::KeyframeDatabase::create(dc);
  if (!db) return Status(db.status().code(), "LoopDetector::create: " + db.status().message());

  auto r = std::make_unique<Impl>(config, vocabulary, camera);
  r->orb = std::move(*orb);
  r->db = std::move(*db);
  const auto pts = static_cast<std::size_t>(config.max_points_per_keyframe);
  r->feats.reserve(config.descriptors_per_keyframe);
  r->corners.reserve(pts);
  r->corner_point.reserve(pts);
  r->depths.reserve(pts);
  r->bow.reserve(config.descriptors_per_keyframe);
  r->prev_bow.reserve(config.descriptors_per_keyframe);
  r->found.resize(static_cast<std::size_t>(config.top_k));
  r->groups.resize(static_cast<std::size_t>(config.top_k));
  r->next_groups.resize(static_cast<std::size_t>(config.top_k));
  r->verify_.resize(static_cast<std::size_t>(config.top_k));
  const auto hist = static_cast<std::size_t>(config.max_keyframes);
  r->history_id.resize(hist);
  r->history_t.resize(hist);
  return std::unique_ptr<LoopDetector>(new LoopDetector(std::move(r)));
}

int LoopDetector::Impl::describe(const ImageView8& img, const SE3& T_w_c, std::span<const Eigen::Vector2f> px,
                                 std::span<const Eigen::Vector3d> p_w, int slot, double* median_depth) {
  corners.clear();
  corner_point.clear();
  const std::size_t n = std::min({px.size(), p_w.size(), static_cast<std::size_t>(config.max_points_per_keyframe)});
  for (std::size_t i = 0; i < n; ++i) {
    corners.push_back(reloc::Corner{px[i].x(), px[i].y()});
    corner_point.push_back(static_cast<int>(i));
  }
  if (!orb->extract(img, corners, &feats)) return 0;
  const SE3 T_c_w = T_w_c.inverse();
  int points = 0;
  depths.clear();
  for (int f = 0; f < feats.size(); ++f) {
    const int g = feats.features[static_cast<std::size_t>(f)].given_index;
    if (g < 0) continue;
    const auto i = static_cast<std::size_t>(corner_point[static_cast<std::size_t>(g)]);
    const double z = (T_c_w * p_w[i]).z();
    if (z <= 0.0) continue;
    depths.push_back(z);
    store.setPoint(slot, points++, feats.descriptors[static_cast<std::size_t>(f)], px[i].cast<double>(), p_w[i]);
  }
  if (!depths.empty()) {
    const auto mid = depths.begin() + static_cast<std::ptrdiff_t>(depths.size() / 2);
    std::nth_element(depths.begin(), mid, depths.end());
    *median_depth = *mid;
  }
  return points;
}

std::int64_t LoopDetector::Impl::searchableUpTo(std::int64_t t_ns) const {
  // history holds the newest keyframes before this one, newest first from history_head - 1.
  const auto cap = static_cast<int>(history_id.size());
  const auto recent_ns = static_cast<std::int64_t>(config.exclude_recent_s * 1e9);
  for (int k = config.exclude_recent_keyframes; k < history_n; ++k) {
    const auto e = static_cast<std::size_t>(((history_head - 1 - k) % cap + cap) % cap);
    if (history_t[e] <= t_ns - recent_ns) return history_id[e];
  }
  return -1;
}

int LoopDetector::Impl::islands(float reference, std::int64_t max_id, const PositionPrior& prior) {
  reloc::QueryParams qp;
  qp.min_score = std::max(config.min_bow_score, config.min_relative_score * reference);
  qp.max_id = static_cast<reloc::KeyframeId>(max_id);
  reloc::IslandParams ip;
  ip.max_gap_ns = static_cast<std::int64_t>(config.island_gap_s * 1e9);
  const int n = db->queryIslands(bow, qp, ip, found);
  // The gate: with a confident prior, an island whose best keyframe lies outside it is dropped.
  if (prior.sigma_m < 0.0 || prior.sigma_m > config.gate_max_sigma_m) return n;
  int kept = 0;
  for (int i = 0; i < n; ++i) {
    const int s = store.findSlot(static_cast<std::int64_t>(found[static_cast<std::size_t>(i)].best_id));
    if (s < 0) continue;
    const double d = (store.slot(s).T_w_c.translation() - prior.p_w).norm();
    if (d <= config.gate_sigmas * prior.sigma_m)
      found[static_cast<std::size_t>(kept++)] = found[static_cast<std::size_t>(i)];
  }
  return kept;
}

int LoopDetector::Impl::updateConsistency(int n_islands) {
  // ORB-SLAM's consistency groups: an island overlapping (in time, give or take island_gap_s)
  // a group of the previous keyframe continues it; the others start new groups.
  const auto gap = static_cast<std::int64_t>(config.island_gap_s * 1e9);
  int n_next = 0, n_verify = 0;
  for (int i = 0; i < n_islands; ++i) {
    const reloc::Island& isl = found[static_cast<std::size_t>(i)];
    const int sf = store.findSlot(static_cast<std::int64_t>(isl.first_id));
    const int sl = store.findSlot(static_cast<std::int64_t>(isl.last_id));
    if (sf < 0 || sl < 0) continue;
    const std::int64_t tf = store.slot(sf).t_ns, tl = store.slot(sl).t_ns;
    int count = 0;
    for (int g = 0; g < n_groups; ++g) {
      const ConsistencyGroup& cg = groups[static_cast<std::size_t>(g)];
      if (tf - gap <= cg.t_last_ns && tl + gap >= cg.t_first_ns) count = std::max(count, cg.count + 1);
    }
    next_groups[static_cast<std::size_t>(n_next++)] = ConsistencyGroup{tf, tl, count};
    if (count >= config.min_consistent && n_verify < config.verify_candidates)
      verify_[static_cast<std::size_t>(n_verify++)] = i;
  }
  std::swap(groups, next_groups);
  n_groups = n_next;
  return n_verify;
}

LoopResult LoopDetector::Impl::add(std::int64_t id, std::int64_t t_ns, const ImageView8& img, const SE3& T_w_c,
                                   std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w,
                                   const PositionPrior& prior) {
  LoopResult out;
  out.query_id = id;
  out.query_t_ns = t_ns;
  ++stats.keyframes;
  if (id < 0 || store.findSlot(id) >= 0 || img.width != camera.width || img.height != camera.height) {
    out.reason = "bad keyframe";
    ++stats.refused;
    return out;
  }
  std::int64_t evicted = -1;
  const int slot = store.acquire(&evicted);
  if (evicted >= 0) (void)db->remove(static_cast<reloc::KeyframeId>(evicted));
  double median_depth = 0.0;
  const int points = describe(img, T_w_c, px, p_w, slot, &median_depth);
  if (points < config.min_keyframe_points ||
      !voc.transform(std::span<const reloc::OrbDescriptor>(feats.descriptors.data(), feats.descriptors.size()), &bow) ||
      !db->add(static_cast<reloc::KeyframeId>(id), t_ns, bow)) {
    out.reason = "too few points";
    ++stats.refused;
    return out;
  }
  store.commit(slot, id, t_ns, T_w_c, points, median_depth);
  // The previous keyframe's score is the reference of a view of the same place.
  const float reference = prev_bow.empty() ? 0.0f : static_cast<float>(reloc::l1Score(bow, prev_bow));
  const std::int64_t max_id = searchableUpTo(t_ns);
  const auto cap = static_cast<int>(history_id.size());
  history_id[static_cast<std::size_t>(history_head)] = id;
  history_t[static_cast<std::size_t>(history_head)] = t_ns;
  history_head = (history_head + 1) % cap;
  history_n = std::min(history_n + 1, cap);
  if (max_id < 0) {
    out.reason = "nothing old enough";
    n_groups = 0;
  } else {
    search(reference, max_id, prior, slot, T_w_c, &out);
  }
  std::swap(bow, prev_bow);
  return out;
}

void LoopDetector::Impl::search(float reference, std::int64_t max_id, const PositionPrior& prior, int slot,
                                const SE3& T_w_c, LoopResult* out) {
  const int n_islands = islands(reference, max_id, prior);
  stats.candidates += static_cast<std::uint64_t>(n_islands);
  const int n_verify = updateConsistency(n_islands);
  stats.consistent += static_cast<std::uint64_t>(n_verify);
  out->reason = n_islands == 0 ? "no candidate" : "not consistent yet";
  LoopResult best = *out;
  for (int k = 0; k < n_verify; ++k) {
    const reloc::Island& isl = found[static_cast<std::size_t>(verify_[static_cast<std::size_t>(k)])];
    const int c = store.findSlot(static_cast<std::int64_t>(isl.best_id));
    if (c < 0) continue;
    LoopResult r = *out;
    r.match_id = static_cast<std::int64_t>(isl.best_id);
    r.match_t_ns = store.slot(c).t_ns;
    r.bow_score = isl.best_score;
    ++stats.verifications;
    if (verifier.verify(slot, c, &r)) {
      r.S_mc_qc = Sim3(store.slot(c).T_w_c).inverse() * r.S_match_query * Sim3(T_w_c);
      ++stats.accepted;
      n_groups = 0;  // the place is closed: consistency is counted afresh
      *out = r;
      return;
    }
    if (k == 0 || r.inliers > best.inliers) best = r;
  }
  *out = best;
}

LoopResult LoopDetector::addKeyframe(std::int64_t keyframe_id, std::int64_t t_ns, const ImageView8& img,
                                     const SE3& T_w_c, std::span<const Eigen::Vector2f> px,
                                     std::span<const Eigen::Vector3d> p_w, const PositionPrior& prior) {
  return impl_->add(keyframe_id, t_ns, img, T_w_c, px, p_w, prior);
}

LoopResult LoopDetector::verifyPair(std::int64_t query_id, std::int64_t match_id) {
  LoopResult r;
  r.query_id = query_id;
  r.match_id = match_id;
  const int q = impl_->store.findSlot(query_id);
  const int c = impl_->store.findSlot(match_id);
  if (q < 0 || c < 0) {
    r.reason = "keyframe not stored";
    return r;
  }
  r.query_t_ns = impl_->store.slot(q).t_ns;
  r.match_t_ns = impl_->store.slot(c).t_ns;
  if (impl_->verifier.verify(q, c, &r)) {
    r.S_mc_qc = Sim3(impl_->store.slot(c).T_w_c).inverse() * r.S_match_query * Sim3(impl_->store.slot(q).T_w_c);
  }
  return r;
}

void LoopDetector::clear() {
  impl_->store.clear();
  impl_->db->clear();
  impl_->prev_bow.clear();
  impl_->n_groups = 0;
  impl_->history_n = 0;
}

}  // namespace flyvo::loop
