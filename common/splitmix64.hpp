#pragma once
// SplitMix64 (Steele, Lea and Flood): a counter stepped by the golden gamma, then mixed. Used
// where a pseudo-random value must follow from integers alone, so that a replayed or resumed
// run draws exactly the same values on every platform.
#include <cstdint>

namespace srslam {

// The generator's increment: 2⁶⁴ divided by the golden ratio, made odd.
constexpr std::uint64_t kSplitMix64Gamma = 0x9e3779b97f4a7c15ULL;

// The generator's output function: every input bit reaches every output bit.
inline std::uint64_t splitmix64_finalise(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace srslam
