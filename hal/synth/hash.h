#pragma once
// Integer hashing for the synthetic renderer. Everything random in flyvo::synth comes from
// these functions of (seed, indices), so results depend neither on thread count nor on the
// standard library (std:: distributions are implementation-defined).

#include <cstdint>

namespace flyvo::synth::detail {

// splitmix64's finaliser: a bijection with good avalanche.
inline std::uint64_t mix64(std::uint64_t x) {
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  x ^= x >> 31;
  return x;
}

inline std::uint64_t hash(std::uint64_t seed, std::uint64_t a) { return mix64(seed + 0x9e3779b97f4a7c15ULL * (a + 1)); }
inline std::uint64_t hash(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  return mix64(hash(seed, a) + 0xd1b54a32d192ed03ULL * (b + 1));
}
inline std::uint64_t hash(std::uint64_t seed, std::uint64_t a, std::uint64_t b, std::uint64_t c) {
  return mix64(hash(seed, a, b) + 0x8cb92ba72f3d8dd7ULL * (c + 1));
}

// Uniform in [0, 1) from the top 24 bits: exact in float and double.
inline float unitFloat(std::uint64_t h) { return static_cast<float>(h >> 40) * (1.0f / 16777216.0f); }
inline double unitDouble(std::uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

// A cheap bounded Gaussian (Irwin-Hall of four 16-bit uniforms, unit variance, |z| < 3.47):
// no libm, so it is bit-identical on every IEEE platform.
inline float gaussianish(std::uint64_t h) {
  const float s = static_cast<float>(h & 0xffff) + static_cast<float>((h >> 16) & 0xffff) +
                  static_cast<float>((h >> 32) & 0xffff) + static_cast<float>(h >> 48);
  // sum of 4 U(0,1) has mean 2 and variance 1/3.
  return (s * (1.0f / 65536.0f) - 2.0f) * 1.7320508f;
}

}  // namespace flyvo::synth::detail
