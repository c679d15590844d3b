#pragma once
// The relocaliser's keyframes: a fixed slot per keyframe with its pose, and per described
// map point its descriptor, world position and (refine_matches) a patch of the keyframe
// around its pixel; plus the BoW database that finds the slots again. Entries are numbered
// slot * max_points_per_keyframe + index. Everything is sized by create(); adding, removing
// and evicting allocate nothing.

#include <cstdint>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/reloc/keyframe_database.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/relocaliser.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc {

class KeyframeStore {
 public:
  struct Slot {
    std::int64_t id = -1;
    std::uint64_t sequence = 0;
    SE3 T_w_c;
    int points = 0;
  };
  // A stored patch is kPatchStore^2 level-0 pixels around its map point's keyframe pixel.
  // The margin around the aligned (8 + 2)^2 patch lets the warp rotate it by any angle at
  // scales up to ~1.15 (1.6 along the axes).
  static constexpr int kPatchStore = 16;

  static Result<std::unique_ptr<KeyframeStore>> create(const RelocaliserConfig& config, int word_count);
  // The BoW database create() makes.
  static KeyframeDatabaseConfig databaseConfig(const RelocaliserConfig& config, int word_count);
  // Bytes create() allocates besides the database (KeyframeDatabase::bytes): the keyframes'
  // descriptors, points, direct index and, with refine_matches, patches.
  static std::size_t bytes(const RelocaliserConfig& config);

  int findSlot(std::int64_t id) const;
  int slotCount() const { return static_cast<int>(slots_.size()); }
  const Slot& slot(int s) const { return slots_[static_cast<std::size_t>(s)]; }
  int live() const { return live_; }
  std::size_t firstEntry(int s) const { return static_cast<std::size_t>(s) * stride_; }
  const Slot& slotOfEntry(std::size_t entry) const { return slots_[entry / stride_]; }

  std::span<const OrbDescriptor> descriptors(int s) const {
    return {desc_.data() + firstEntry(s), static_cast<std::size_t>(slot(s).points)};
  }
  std::span<const Eigen::Vector3d> points(int s) const {
    return {p_w_.data() + firstEntry(s), static_cast<std::size_t>(slot(s).points)};
  }
  const OrbDescriptor& descriptor(std::size_t entry) const { return desc_[entry]; }
  const Eigen::Vector3d& point(std::size_t entry) const { return p_w_[entry]; }
  // The slot's direct index (direct_index_level > 0 only).
  const FeatureVector& directIndex(int s) const { return direct_[static_cast<std::size_t>(s)]; }
  // The entry's patch and its map point's position inside it; false when none was kept
  // (too near the border).
  bool patch(std::size_t entry, ImageView8* view, Eigen::Vector2f* at) const;

  // A free slot, or the oldest keyframe's, released (its id in *evicted, else -1).
  int acquireSlot(std::int64_t* evicted);
  void setPoint(std::size_t entry, const OrbDescriptor& descriptor, const Eigen::Vector3d& p_w) {
    desc_[entry] = descriptor;
    p_w_[entry] = p_w;
  }
  // Keeps the patch around keyframe pixel px for `entry`.
  void storePatch(const ImageView8& img, const Eigen::Vector2f& px, std::size_t entry);
  // Swaps `fv` with the slot's direct index (buffers, no copy).
  void swapDirectIndex(int s, FeatureVector* fv) { std::swap(direct_[static_cast<std::size_t>(s)], *fv); }
  // Indexes the slot's BoW vector and makes the slot live.
  Status commit(int s, std::int64_t id, const SE3& T_w_c, int points, const BowVector& bow);
  void remove(std::int64_t id);  // unknown ids are ignored
  void clear();

  int query(const BowVector& bow, const QueryParams& params, std::span<QueryResult> out) {
    return db_->query(bow, params, out);
  }

 private:
  KeyframeStore() = default;
  void releaseSlot(int s);

  std::size_t stride_ = 0;  // max_points_per_keyframe
  std::unique_ptr<KeyframeDatabase> db_;
  std::vector<Slot> slots_;
  int live_ = 0;
  std::uint64_t next_sequence_ = 0;
  std::vector<OrbDescriptor> desc_;
  std::vector<Eigen::Vector3d> p_w_;
  std::vector<FeatureVector> direct_;
  std::vector<std::uint8_t> patch_;
  std::vector<Eigen::Vector2f> patch_px_;  // x < 0: no patch
};

}  // namespace flyvo::reloc
