#include "lab_pass.hpp"

#include <cmath>

namespace imucal::detail {

// target_clones: the same loop for AVX-512, AVX2 and the x86-64 baseline (SSE2), chosen at load
// time by the CPU (GCC function multi-versioning through an ifunc). On other architectures the
// attribute is left out and the compiler's default vector width applies. The vector widths sum
// in a different order, so results differ between machines in the last few bits (about 1e-14
// relative), far below any tolerance of the fit.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define IMUCAL_VECTOR_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define IMUCAL_VECTOR_CLONES
#endif

IMUCAL_VECTOR_CLONES
std::array<double, 12> labProjectionSums(const double* dx, const double* dy, const double* dz,
                                         std::size_t n, const std::array<double, 9>& a,
                                         const std::array<double, 3>& c) {
  const double a00 = a[0], a01 = a[1], a02 = a[2], a10 = a[3], a11 = a[4], a12 = a[5],
               a20 = a[6], a21 = a[7], a22 = a[8];
  const double c0 = c[0], c1 = c[1], c2 = c[2];
  double g0 = 0, g1 = 0, g2 = 0, g3 = 0, g4 = 0, g5 = 0, g6 = 0, g7 = 0, g8 = 0, g9 = 0, g10 = 0,
         g11 = 0;
#pragma omp simd reduction(+ : g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11)
  for (std::size_t i = 0; i < n; ++i) {
    const double x = dx[i], y = dy[i], z = dz[i];
    const double y0 = a00 * x + a01 * y + a02 * z + c0;
    const double y1 = a10 * x + a11 * y + a12 * z + c1;
    const double y2 = a20 * x + a21 * y + a22 * z + c2;
    // Branch-free, so the loop vectorises: adding 1e-300 leaves every |y|² above ~1e-284
    // unchanged, and at y = 0 the projection is 0·1e150 = 0.
    const double inv = 1.0 / std::sqrt(y0 * y0 + y1 * y1 + y2 * y2 + 1e-300);
    const double p0 = y0 * inv, p1 = y1 * inv, p2 = y2 * inv;
    g0 += x * p0; g1 += x * p1; g2 += x * p2;
    g3 += y * p0; g4 += y * p1; g5 += y * p2;
    g6 += z * p0; g7 += z * p1; g8 += z * p2;
    g9 += p0;     g10 += p1;    g11 += p2;
  }
  return {g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11};
}

}  // namespace imucal::detail
