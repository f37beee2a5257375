#pragma once
// The per-iteration pass of the lab (Dorveaux) fit, in its own translation unit so that it alone
// is compiled with -fopenmp-simd -fno-math-errno (see estimator/CMakeLists.txt): the pass is one
// square root and one division per sample, and only vectorised code brings it to about 1 ns per
// sample and iteration.
#include <array>
#include <cstddef>

namespace imucal::detail {

/// With y_i = A·d_i + c (A row-major in a[9]), the twelve sums
///   g[3r + k] = Σ d_i(r) · y_i(k)/|y_i|   (r, k = 0..2)   and   g[9 + k] = Σ y_i(k)/|y_i|,
/// over the centred samples d_i stored by coordinate (dx, dy, dz, n values each). A sample with
/// y = 0 contributes nothing (its projection is taken as 0).
[[nodiscard]] std::array<double, 12> labProjectionSums(const double* dx, const double* dy,
                                                       const double* dz, std::size_t n,
                                                       const std::array<double, 9>& a,
                                                       const std::array<double, 3>& c);

}  // namespace imucal::detail
