#pragma once
// Standard normal variates made by hand from std::mt19937_64's raw output (Box–Muller), so a
// seeded test draws the same numbers with every standard library.
#include <imucal/estimator/types.hpp>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>

namespace imucal::test {

class Normal {
 public:
  explicit Normal(std::uint64_t seed) : rng_(seed) {}
  double operator()() {
    const double u1 = (static_cast<double>(rng_() >> 11U) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng_() >> 11U) * 0x1.0p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  /// A vector of three independent N(0, σ²) draws.
  Vec3 vec(double sigma) { return sigma * Vec3((*this)(), (*this)(), (*this)()); }

 private:
  std::mt19937_64 rng_;
};

}  // namespace imucal::test
