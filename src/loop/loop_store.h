#pragma once
// The loop detector's keyframes: a fixed slot per keyframe with its time, pose, and per
// described map point its ORB descriptor, pixel and world point (the odometry's world when the
// keyframe was made). Entries are numbered slot * max_points_per_keyframe + index. Sized by
// the constructor; adding and evicting allocate nothing.

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "flyvo/geometry/se3.h"
#include "flyvo/reloc/orb.h"

namespace flyvo::loop {

class LoopStore {
 public:
  struct Slot {
    std::int64_t id = -1;
    std::int64_t t_ns = 0;
    std::uint64_t sequence = 0;  // insertion order
    SE3 T_w_c;
    int points = 0;
    double median_depth = 0.0;
  };

  LoopStore(int max_keyframes, int max_points);

  int slotCount() const { return static_cast<int>(slots_.size()); }
  int live() const { return live_; }
  const Slot& slot(int s) const { return slots_[static_cast<std::size_t>(s)]; }
  int findSlot(std::int64_t id) const;
  // The live slot inserted `offset` places after (or, negative, before) slot s; -1 if none.
  int neighbour(int s, int offset) const;

  std::span<const reloc::OrbDescriptor> descriptors(int s) const { return {&desc_[first(s)], count(s)}; }
  std::span<const Eigen::Vector3d> points(int s) const { return {&p_w_[first(s)], count(s)}; }
  std::span<const Eigen::Vector2d> pixels(int s) const { return {&px_[first(s)], count(s)}; }

  // A free slot, or the oldest keyframe's (its id in *evicted, else -1). Then fill its entries
  // through the set* calls and commit().
  int acquire(std::int64_t* evicted);
  void setPoint(int s, int i, const reloc::OrbDescriptor& d, const Eigen::Vector2d& px, const Eigen::Vector3d& p_w);
  void commit(int s, std::int64_t id, std::int64_t t_ns, const SE3& T_w_c, int points, double median_depth);
  void clear();

 private:
  std::size_t first(int s) const { return static_cast<std::size_t>(s) * stride_; }
  std::size_t count(int s) const { return static_cast<std::size_t>(slot(s).points); }

  std::size_t stride_;
  std::vector<Slot> slots_;
  int live_ = 0;
  std::uint64_t next_sequence_ = 0;
  std::vector<reloc::OrbDescriptor> desc_;
  std::vector<Eigen::Vector2d> px_;
  std::vector<Eigen::Vector3d> p_w_;
};

}  // namespace flyvo::loop
