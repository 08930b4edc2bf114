// Deterministic, portable random numbers for scenario generation.
//
// The same seed must give the same episode on every machine, so nothing here uses
// std::uniform_real_distribution, std::normal_distribution or std::poisson_distribution (their
// algorithms are implementation-defined). The generator is xoshiro256** seeded through
// splitmix64; doubles are built from the top 53 bits; the normal and Poisson samplers below are
// written out so that their draws are fixed too.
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

  // Standard normal (Box-Muller, the sine half discarded): two uniforms per draw.
  double normal();

  // Poisson with mean `mean` in [0, 50] (Knuth's product of uniforms: mean + 1 uniforms on
  // average); 0 when mean <= 0.
  int poisson(double mean);

  // Advances the state by 2^128 draws (xoshiro256**'s jump): a stream that does not overlap the
  // one of the same seed for any practical length.
  void jump();

 private:
  std::uint64_t s_[4];
};

}  // namespace pas
