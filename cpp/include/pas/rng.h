// Deterministic, portable random numbers for scenario generation.
//
// The same seed must give the same episode on every machine, so nothing here uses
// std::uniform_real_distribution (its algorithm is implementation-defined). The generator is
// xoshiro256** seeded through splitmix64; doubles are built from the top 53 bits.
#pragma once

#include <cstdint>

namespace pas {

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0) { reseed(seed); }

  void reseed(std::uint64_t seed);

  // Next raw 64-bit value.
  std::uint64_t next_u64();

  // Uniform in [0, 1), 53 bits of resolution.
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }

  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  std::uint64_t s_[4];
};

}  // namespace pas
