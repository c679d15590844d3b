#include "keyframe_store.h"

#include <algorithm>
#include <cmath>

namespace flyvo::reloc {

KeyframeDatabaseConfig KeyframeStore::databaseConfig(const RelocaliserConfig& config, int word_count) {
  // Every BoW vector has at most descriptors_per_keyframe words, so these postings can never
  // run out before the slots do; kReject makes any disagreement with our own slots an error
  // instead of a silent eviction.
  KeyframeDatabaseConfig dc;
  dc.word_count = word_count;
  dc.max_keyframes = config.max_keyframes;
  dc.max_postings = config.max_keyframes * config.descriptors_per_keyframe;
  dc.eviction = EvictionPolicy::kReject;
  return dc;
}

std::size_t KeyframeStore::bytes(const RelocaliserConfig& config) {
  const auto kfs = static_cast<std::size_t>(config.max_keyframes);
  const auto pts = static_cast<std::size_t>(config.max_points_per_keyframe);
  std::size_t total = kfs * sizeof(Slot) + kfs * pts * (sizeof(OrbDescriptor) + sizeof(Eigen::Vector3d));
  if (config.refine_matches) {
    total += kfs * pts * (static_cast<std::size_t>(kPatchStore * kPatchStore) + sizeof(Eigen::Vector2f));
  }
  if (config.direct_index_level > 0) total += kfs * (sizeof(FeatureVector) + pts * sizeof(FeatureNodeEntry));
  return total;
}

Result<std::unique_ptr<KeyframeStore>> KeyframeStore::create(const RelocaliserConfig& config, int word_count) {
  auto db = KeyframeDatabase::create(databaseConfig(config, word_count));
  if (!db) return db.status();

  std::unique_ptr<KeyframeStore> s(new KeyframeStore());
  s->db_ = std::move(*db);
  const auto kfs = static_cast<std::size_t>(config.max_keyframes);
  const auto pts = static_cast<std::size_t>(config.max_points_per_keyframe);
  s->stride_ = pts;
  s->slots_.resize(kfs);
  s->desc_.resize(kfs * pts);
  s->p_w_.resize(kfs * pts);
  if (config.refine_matches) {
    s->patch_.resize(kfs * pts * static_cast<std::size_t>(kPatchStore * kPatchStore));
    s->patch_px_.resize(kfs * pts);
  }
  if (config.direct_index_level > 0) {
    s->direct_.reserve(kfs);
    for (std::size_t i = 0; i < kfs; ++i) s->direct_.emplace_back(config.max_points_per_keyframe);
  }
  return s;
}

int KeyframeStore::findSlot(std::int64_t id) const {
  if (id < 0) return -1;
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].id == id) return static_cast<int>(i);
  return -1;
}

void KeyframeStore::releaseSlot(int s) {
  Slot& sl = slots_[static_cast<std::size_t>(s)];
  (void)db_->remove(static_cast<KeyframeId>(sl.id));
  sl = Slot{};
  --live_;
}

void KeyframeStore::remove(std::int64_t id) {
  const int s = findSlot(id);
  if (s >= 0) releaseSlot(s);
}

void KeyframeStore::clear() {
  for (Slot& s : slots_) s = Slot{};
  db_->clear();
  live_ = 0;
}

int KeyframeStore::acquireSlot(std::int64_t* evicted) {
  *evicted = -1;
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].id < 0) return static_cast<int>(i);
  int oldest = 0;
  for (std::size_t i = 1; i < slots_.size(); ++i)
    if (slots_[i].sequence < slots_[static_cast<std::size_t>(oldest)].sequence) oldest = static_cast<int>(i);
  *evicted = slots_[static_cast<std::size_t>(oldest)].id;
  releaseSlot(oldest);
  return oldest;
}

Status KeyframeStore::commit(int s, std::int64_t id, const SE3& T_w_c, int points, const BowVector& bow) {
  if (Status st = db_->add(static_cast<KeyframeId>(id), static_cast<std::int64_t>(next_sequence_), bow); !st) return st;
  Slot& sl = slots_[static_cast<std::size_t>(s)];
  sl.id = id;
  sl.sequence = next_sequence_++;
  sl.T_w_c = T_w_c;
  sl.points = points;
  ++live_;
  return Status::ok();
}

void KeyframeStore::storePatch(const ImageView8& img, const Eigen::Vector2f& px, std::size_t entry) {
  // Whole pixels around the point, its sub-pixel position kept beside them: the warp at query
  // time then interpolates the keyframe's pixels once, not a resampled copy of them.
  constexpr int kHalf = kPatchStore / 2 - 1;
  const int x0 = static_cast<int>(std::floor(px.x())) - kHalf;
  const int y0 = static_cast<int>(std::floor(px.y())) - kHalf;
  Eigen::Vector2f& at = patch_px_[entry];
  if (x0 < 0 || y0 < 0 || x0 + kPatchStore > img.width || y0 + kPatchStore > img.height) {
    at = Eigen::Vector2f(-1.0f, -1.0f);
    return;
  }
  std::uint8_t* dst = patch_.data() + entry * static_cast<std::size_t>(kPatchStore * kPatchStore);
  for (int r = 0; r < kPatchStore; ++r)
    std::copy_n(img.data + (y0 + r) * img.stride + x0, kPatchStore, dst + r * kPatchStore);
  at = Eigen::Vector2f(px.x() - static_cast<float>(x0), px.y() - static_cast<float>(y0));
}

bool KeyframeStore::patch(std::size_t entry, ImageView8* view, Eigen::Vector2f* at) const {
  *at = patch_px_[entry];
  if (at->x() < 0.0f) return false;
  const auto patch_bytes = static_cast<std::size_t>(kPatchStore * kPatchStore);
  *view = ImageView8{patch_.data() + entry * patch_bytes, kPatchStore, kPatchStore, kPatchStore};
  return true;
}

}  // namespace flyvo::reloc
