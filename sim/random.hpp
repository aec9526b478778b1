#pragma once
/// \file random.hpp
/// Portable random numbers for the synthesis: a scene must be a pure function of (mesh, config)
/// on every standard library.

#include <cmath>
#include <cstdint>
#include <random>

namespace binpick {

/// Deterministic random numbers for a seed. The distributions are written out because the
/// algorithms of std::uniform_real_distribution / std::normal_distribution are
/// implementation-defined, and a scene must be a pure function of (mesh, config) everywhere.
class SynthRandom {
 public:
  explicit SynthRandom(std::uint64_t seed) : engine_(seed) {}
  /// Uniform in [0, 1) from the top 53 bits of one draw.
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Standard normal by the Box-Muller transform (Box & Muller 1958, Ann. Math. Stat. 29(2)),
  /// one value per pair of uniforms so every call consumes the same amount of the stream.
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]: log() stays finite
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace binpick
