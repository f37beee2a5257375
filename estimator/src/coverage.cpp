#include <imucal/estimator/coverage.hpp>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace imucal {

int directionCell(const Vec3& u) {
  const double ax = std::abs(u(0));
  const double ay = std::abs(u(1));
  const double az = std::abs(u(2));
  const int axis = ax >= ay ? (ax >= az ? 0 : 2) : (ay >= az ? 1 : 2);
  const double m = u(axis);
  const int face = 2 * axis + (m < 0 ? 1 : 0);
  const double s = u((axis + 1) % 3) / std::abs(m);  // in [−1, 1]
  const double t = u((axis + 2) % 3) / std::abs(m);
  const auto bin = [](double v) { return std::min(2, std::max(0, static_cast<int>((v + 1.0) * 1.5))); };
  return face * 9 + bin(s) * 3 + bin(t);
}

double coverageFraction(const std::array<double, kDirectionCells>& cells, double min_weight, double spread) {
  int seen = 0;
  for (double c : cells) seen += c >= min_weight ? 1 : 0;
  return std::min(static_cast<double>(seen) / kDirectionCells, spread);
}

std::string missingDirections(const std::array<double, kDirectionCells>& cells, double min_weight) {
  static const char* const kFace[6] = {"+x", "−x", "+y", "−y", "+z", "−z"};
  std::string out;
  for (int f = 0; f < 6; ++f) {
    int seen = 0;
    for (int k = 0; k < 9; ++k) seen += cells[static_cast<std::size_t>(f * 9 + k)] >= min_weight ? 1 : 0;
    if (seen > 3) continue;
    if (!out.empty()) out += ", ";
    out += std::string(kFace[f]) + (seen == 0 ? " never reached" : " seen in " + std::to_string(seen) + " of 9 cells");
  }
  return out;
}

DirectionCoverage directionCoverage(std::span<const Vec3> m, const Mat3& A, const Vec3& b, double min_weight) {
  std::array<double, kDirectionCells> cells{};
  Mat3 second = Mat3::Zero();
  std::size_t n = 0;
  for (const Vec3& x : m) {
    const Vec3 y = A * (x - b);
    const double len = y.norm();
    if (!(len > 0.0) || !std::isfinite(len)) continue;
    const Vec3 u = y / len;
    cells[static_cast<std::size_t>(directionCell(u))] += 1.0;
    second += u * u.transpose();
    ++n;
  }
  if (!(min_weight > 0.0)) {
    min_weight = std::clamp(static_cast<double>(n) / (2.0 * kDirectionCells), 1.0, kCoverageMinWeight);
  }
  DirectionCoverage c;
  if (n == 0) {
    c.missing = missingDirections(cells, min_weight);
    c.never_reached = true;
    return c;
  }
  const double lmin =
      Eigen::SelfAdjointEigenSolver<Mat3>(second / static_cast<double>(n), Eigen::EigenvaluesOnly).eigenvalues()(0);
  c.spread = std::clamp(3.0 * lmin, 0.0, 1.0);
  c.fraction = coverageFraction(cells, min_weight, c.spread);
  for (double w : cells) c.cells_seen += w >= min_weight ? 1 : 0;
  c.missing = missingDirections(cells, min_weight);
  for (int f = 0; f < 6; ++f) {
    bool any = false;
    for (int k = 0; k < 9; ++k) any = any || cells[static_cast<std::size_t>(f * 9 + k)] >= min_weight;
    c.never_reached = c.never_reached || !any;
  }
  return c;
}

}  // namespace imucal
