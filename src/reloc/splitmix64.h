#pragma once
// splitmix64 (Steele, Lea and Flood): tiny, well mixed and identical on every platform and
// standard library (std:: distributions are not), for the vocabulary's k-means++ seeding and
// the ORB pattern. Private to flyvo::reloc.

#include <cstdint>

namespace flyvo::reloc::detail {

struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, n) for n > 0 (the modulo bias is below 2^-40 for our n).
  std::uint64_t below(std::uint64_t n) { return next() % n; }
  // Uniform in [0, 1) with 53 bits.
  double unit() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
};

}  // namespace flyvo::reloc::detail
