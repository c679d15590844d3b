#include "flyvo/hal/sequence_tracker.h"

#include <algorithm>

namespace flyvo::hal {

SequenceTracker::SequenceTracker(int counter_bits, bool zero_reserved) { setCounter(counter_bits, zero_reserved); }

void SequenceTracker::setCounter(int counter_bits, bool zero_reserved) {
  bits_ = std::clamp(counter_bits, 1, 64);
  zero_reserved_ = zero_reserved;
  modulus_ = bits_ == 64 ? 0 : (std::uint64_t{1} << bits_);
  if (zero_reserved_ && modulus_ != 0) modulus_ -= 1;
  reset();
}

void SequenceTracker::reset() {
  have_last_ = false;
  rebase_pending_ = false;
  last_index_ = 0;
  sequence_ = 0;
  frames_ = 0;
  dropped_ = 0;
}

void SequenceTracker::rebase() {
  if (have_last_) rebase_pending_ = true;
}

std::uint64_t SequenceTracker::toIndex(std::uint64_t raw) const {
  std::uint64_t index = raw;
  if (zero_reserved_ && index > 0) index -= 1;
  return modulus_ == 0 ? index : index % modulus_;
}

SequenceTracker::Step SequenceTracker::update(std::uint64_t raw_counter) {
  const std::uint64_t index = toIndex(raw_counter);
  Step step;
  ++frames_;
  if (!have_last_) {
    have_last_ = true;
    last_index_ = index;
    sequence_ = index;
    step.sequence = sequence_;
    return step;
  }
  if (rebase_pending_) {
    rebase_pending_ = false;
    last_index_ = index;
    sequence_ += 1;
    step.sequence = sequence_;
    step.restarted = true;
    return step;
  }
  // Forward distance on the counter's circle; more than half way round means it went back.
  const std::uint64_t delta = modulus_ == 0 ? index - last_index_ : (index + modulus_ - last_index_) % modulus_;
  const std::uint64_t half = modulus_ == 0 ? (std::uint64_t{1} << 63) : modulus_ / 2;
  if (delta == 0 || delta > half) {
    // A repeat or a jump back: the device restarted its counter. Keep our sequence increasing.
    last_index_ = index;
    sequence_ += 1;
    step.sequence = sequence_;
    step.restarted = true;
    return step;
  }
  last_index_ = index;
  sequence_ += delta;
  const std::uint64_t missing = delta - 1;
  dropped_ += missing;
  step.sequence = sequence_;
  step.dropped_before = static_cast<std::uint32_t>(std::min<std::uint64_t>(missing, UINT32_MAX));
  return step;
}

}  // namespace flyvo::hal
