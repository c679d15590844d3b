#pragma once
// The id of a camera frame as the tracker counts them: unique within a run, increasing and
// never reused. A keyframe is named by the id of its frame wherever it is named across
// modules or over time (the depth filter's seeds, the relocaliser's database, the messages
// between tracker and mapper); the map's map::KeyframeSlot is recycled and names a keyframe
// only while the map holds it. A struct, so that neither can be passed for the other, nor for
// any other integer.

#include <compare>
#include <cstdint>

namespace flyvo {

struct FrameId {
  std::int64_t value = -1;  // -1: none

  constexpr FrameId() = default;
  constexpr explicit FrameId(std::int64_t v) : value(v) {}
  constexpr bool valid() const { return value >= 0; }
  friend constexpr auto operator<=>(FrameId, FrameId) = default;
};

}  // namespace flyvo
