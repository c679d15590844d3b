#include "loop_store.h"

namespace flyvo::loop {

LoopStore::LoopStore(int max_keyframes, int max_points)
    : stride_(static_cast<std::size_t>(max_points)),
      slots_(static_cast<std::size_t>(max_keyframes)),
      // Written once here, so that every page is resident from the start and memory stays flat
      // as the slots fill.
      desc_(slots_.size() * stride_, reloc::OrbDescriptor{}),
      px_(slots_.size() * stride_, Eigen::Vector2d::Zero()),
      p_w_(slots_.size() * stride_, Eigen::Vector3d::Zero()) {}

int LoopStore::findSlot(std::int64_t id) const {
  if (id < 0) return -1;
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].id == id) return static_cast<int>(i);
  return -1;
}

int LoopStore::neighbour(int s, int offset) const {
  // Sequences are given at commit and the oldest is evicted first, so the live ones are
  // consecutive: the neighbour is the slot holding sequence + offset.
  const auto want = static_cast<std::int64_t>(slot(s).sequence) + offset;
  if (want < 0) return -1;
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].id >= 0 && slots_[i].sequence == static_cast<std::uint64_t>(want)) return static_cast<int>(i);
  return -1;
}

int LoopStore::acquire(std::int64_t* evicted) {
  *evicted = -1;
  int oldest = -1;
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    if (slots_[i].id < 0) return static_cast<int>(i);
    if (oldest < 0 || slots_[i].sequence < slot(oldest).sequence) oldest = static_cast<int>(i);
  }
  *evicted = slots_[static_cast<std::size_t>(oldest)].id;
  slots_[static_cast<std::size_t>(oldest)] = Slot{};
  --live_;
  return oldest;
}

void LoopStore::setPoint(int s, int i, const reloc::OrbDescriptor& d, const Eigen::Vector2d& px,
                         const Eigen::Vector3d& p_w) {
  const std::size_t e = first(s) + static_cast<std::size_t>(i);
  desc_[e] = d;
  px_[e] = px;
  p_w_[e] = p_w;
}

void LoopStore::commit(int s, std::int64_t id, std::int64_t t_ns, const SE3& T_w_c, int points, double median_depth) {
  Slot& sl = slots_[static_cast<std::size_t>(s)];
  sl = Slot{id, t_ns, next_sequence_++, T_w_c, points, median_depth};
  ++live_;
}

void LoopStore::clear() {
  for (Slot& s : slots_) s = Slot{};
  live_ = 0;
}

}  // namespace flyvo::loop
