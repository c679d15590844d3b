#pragma once
// Turns a device's wrapping frame counter into a 64-bit sequence and counts the frames that
// went missing between two deliveries. V4L2 counts on 32 bits; GigE Vision block ids count on
// 16 bits and skip 0 (id 0 is reserved), so 65535 is followed by 1.

#include <cstdint>

namespace flyvo::hal {

class SequenceTracker {
 public:
  struct Step {
    std::uint64_t sequence = 0;        // unwrapped
    std::uint32_t dropped_before = 0;  // counter values skipped since the previous frame
    bool restarted = false;            // the counter jumped back: device reset or reconnect
  };

  // counter_bits in 1..64. zero_reserved: the counter never takes the value 0.
  explicit SequenceTracker(int counter_bits = 32, bool zero_reserved = false);

  void setCounter(int counter_bits, bool zero_reserved);

  // Forgets everything: the next frame starts the sequence at its own counter value.
  void reset();
  // The device counter is about to restart (reopen, reconnect): the next frame continues the
  // unwrapped sequence right after the last one, with no drop counted across the restart.
  void rebase();

  Step update(std::uint64_t raw_counter);

  std::uint64_t framesSeen() const { return frames_; }
  std::uint64_t totalDropped() const { return dropped_; }

 private:
  std::uint64_t toIndex(std::uint64_t raw) const;

  int bits_ = 32;
  bool zero_reserved_ = false;
  std::uint64_t modulus_ = 0;  // 0 means 2^64 (no wrap in practice)
  bool have_last_ = false;
  bool rebase_pending_ = false;
  std::uint64_t last_index_ = 0;
  std::uint64_t sequence_ = 0;
  std::uint64_t frames_ = 0;
  std::uint64_t dropped_ = 0;
};

}  // namespace flyvo::hal
