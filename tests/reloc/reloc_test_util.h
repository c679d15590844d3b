#pragma once
// Synthetic binary descriptors for the reloc tests: clusters around random centres, with a
// generator of our own so the data is the same on every platform.

#include <cstdint>
#include <vector>

#include "flyvo/reloc/orb.h"

namespace flyvo::reloc::testing {

struct Rng {
  std::uint64_t s;
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  int below(int n) { return static_cast<int>(next() % static_cast<std::uint64_t>(n)); }
};

inline OrbDescriptor randomDescriptor(Rng& rng) { return {rng.next(), rng.next(), rng.next(), rng.next()}; }

inline OrbDescriptor flipBits(OrbDescriptor d, int flips, Rng& rng) {
  for (int i = 0; i < flips; ++i) {
    const int b = rng.below(256);
    d[static_cast<std::size_t>(b >> 6)] ^= 1ull << (b & 63);
  }
  return d;
}

// `images` images of `per_image` descriptors; image i draws from the centres of "place"
// i % places, each place owning `centres_per_place` centres.
struct ClusteredSet {
  std::vector<OrbDescriptor> centres;
  std::vector<OrbDescriptor> descriptors;
  std::vector<std::uint32_t> offsets{0};
};

inline ClusteredSet makeClusteredSet(int places, int centres_per_place, int images, int per_image, int flips,
                                     std::uint64_t seed) {
  Rng rng{seed};
  ClusteredSet set;
  for (int c = 0; c < places * centres_per_place; ++c) set.centres.push_back(randomDescriptor(rng));
  for (int i = 0; i < images; ++i) {
    const int place = i % places;
    for (int j = 0; j < per_image; ++j) {
      const int c = place * centres_per_place + rng.below(centres_per_place);
      set.descriptors.push_back(flipBits(set.centres[static_cast<std::size_t>(c)], flips, rng));
    }
    set.offsets.push_back(static_cast<std::uint32_t>(set.descriptors.size()));
  }
  return set;
}

}  // namespace flyvo::reloc::testing
