// The World Magnetic Model: the coefficient file's text, the field at a point, the decimal year.
// The equations and their sources are in wmm.hpp.
#include <imucal/estimator/units.hpp>
#include <imucal/estimator/wmm.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <system_error>

namespace imucal {

namespace {

constexpr double kWgs84A = 6378.137;               // semi-major axis [km]
constexpr double kWgs84F = 1.0 / 298.257223563;    // flattening [1]
constexpr double kWgs84E2 = kWgs84F * (2.0 - kWgs84F);  // first eccentricity squared [1]
constexpr double kReferenceRadius = 6371.2;        // the model's a_r [km]
constexpr int kMaxDegree = 133;                    // the WMMHR's degree; the WMM has 12

std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool toDouble(std::string_view s, double& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc{} && p == s.data() + s.size() && std::isfinite(v);
}

bool toInt(std::string_view s, int& v) {
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc{} && p == s.data() + s.size();
}

bool allNines(std::string_view line) {
  const auto w = words(line);
  return w.size() == 1 && std::all_of(w[0].begin(), w[0].end(), [](char c) { return c == '9'; });
}

}  // namespace

Result<WmmModel, std::string> parseWmmCoefficients(std::string_view text, std::string_view where) {
  const std::string file(where);
  WmmModel model;
  std::vector<char> seen;  // per index(n, m)
  std::vector<double> row(6);
  bool have_header = false;
  bool ended = false;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  auto fail = [&](const std::string& why) {
    return Unexpected{file + ":" + std::to_string(line_no) + ": " + why};
  };
  while (pos < text.size() && !ended) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const auto w = words(line);
    if (w.empty()) continue;
    if (!have_header) {
      if (w.size() != 3 || !toDouble(w[0], model.epoch)) {
        return fail("expected the header 'EPOCH MODEL-NAME RELEASE-DATE' (e.g. '2025.0 WMM-2025 "
                    "11/13/2024'), found '" + std::string(line) + "'");
      }
      if (model.epoch < 1900.0 || model.epoch > 2200.0) {
        return fail("the epoch " + std::string(w[0]) + " is not a year between 1900 and 2200");
      }
      model.name = std::string(w[1]);
      model.release_date = std::string(w[2]);
      have_header = true;
      continue;
    }
    if (allNines(line)) {
      ended = true;
      break;
    }
    if (w.size() != 6) {
      return fail("expected 'n m g h g_dot h_dot' (6 numbers), found " + std::to_string(w.size()) +
                  " fields: '" + std::string(line) + "'");
    }
    int n = 0;
    int m = 0;
    if (!toInt(w[0], n) || n < 1 || n > kMaxDegree) {
      return fail("the degree n '" + std::string(w[0]) + "' is not an integer in 1.." +
                  std::to_string(kMaxDegree));
    }
    if (!toInt(w[1], m) || m < 0) {
      return fail("the order m '" + std::string(w[1]) + "' is not an integer >= 0");
    }
    if (m > n) {
      return fail("the order m = " + std::to_string(m) + " is above the degree n = " + std::to_string(n));
    }
    for (std::size_t k = 2; k < 6; ++k) {
      if (!toDouble(w[k], row[k])) {
        static const char* const kNames[] = {"", "", "g", "h", "g_dot", "h_dot"};
        return fail(std::string("the coefficient ") + kNames[k] + " '" + std::string(w[k]) +
                    "' is not a finite number");
      }
    }
    const std::size_t i = WmmModel::index(n, m);
    if (i >= seen.size()) {
      const std::size_t size = WmmModel::index(n, n) + 1;
      seen.resize(size, 0);
      model.g.resize(size, 0.0);
      model.h.resize(size, 0.0);
      model.g_dot.resize(size, 0.0);
      model.h_dot.resize(size, 0.0);
    }
    if (seen[i] != 0) {
      return fail("n = " + std::to_string(n) + ", m = " + std::to_string(m) + " appears twice");
    }
    seen[i] = 1;
    model.g[i] = row[2];
    model.h[i] = row[3];
    model.g_dot[i] = row[4];
    model.h_dot[i] = row[5];
    model.max_degree = std::max(model.max_degree, n);
  }
  if (!have_header) return Unexpected{file + ": empty: no header line and no coefficients"};
  if (model.max_degree == 0) {
    return Unexpected{file + ": no coefficient lines after the header"};
  }
  for (int n = 1; n <= model.max_degree; ++n) {
    for (int m = 0; m <= n; ++m) {
      const std::size_t i = WmmModel::index(n, m);
      if (i >= seen.size() || seen[i] == 0) {
        return Unexpected{file + ": the coefficients of n = " + std::to_string(n) + ", m = " +
                          std::to_string(m) + " are missing (the file goes up to degree " +
                          std::to_string(model.max_degree) + ")"};
      }
    }
  }
  return model;
}

GeomagneticField evaluateWmm(const WmmModel& model, double latitude_deg, double longitude_deg,
                             double height_km, double decimal_year) {
  const int N = model.max_degree;
  // 1. Geodetic to geocentric spherical coordinates.
  const double phi = latitude_deg * kDegToRad;
  const double lambda = longitude_deg * kDegToRad;
  const double sin_phi = std::sin(phi);
  const double rc = kWgs84A / std::sqrt(1.0 - kWgs84E2 * sin_phi * sin_phi);
  const double p = (rc + height_km) * std::cos(phi);
  const double z = (rc * (1.0 - kWgs84E2) + height_km) * sin_phi;
  const double r = std::hypot(p, z);
  const double phi_c = std::asin(std::clamp(z / r, -1.0, 1.0));
  // Colatitude θ = 90° − φ': cos θ = sin φ', sin θ = cos φ' (>= 0).
  const double cos_t = std::sin(phi_c);
  const double sin_t = std::cos(phi_c);

  // 3. Schmidt semi-normalised P̆ₙᵐ(cos θ), dP̆ₙᵐ/dθ, and at the poles P̆ₙ¹ / sin θ.
  const std::size_t size = WmmModel::index(N, N) + 1;
  std::vector<double> P(size, 0.0), dP(size, 0.0);
  P[0] = 1.0;
  for (int n = 1; n <= N; ++n) {
    // The sectoral term m = n.
    const std::size_t nn = WmmModel::index(n, n);
    const std::size_t prev = WmmModel::index(n - 1, n - 1);
    const double k = n == 1 ? 1.0 : std::sqrt((2.0 * n - 1.0) / (2.0 * n));
    P[nn] = k * sin_t * P[prev];
    dP[nn] = k * (cos_t * P[prev] + sin_t * dP[prev]);
    // The terms m < n.
    for (int m = 0; m < n; ++m) {
      const std::size_t i = WmmModel::index(n, m);
      const std::size_t i1 = WmmModel::index(n - 1, m);
      const double a = 2.0 * n - 1.0;
      const double b = n - 2 >= m ? std::sqrt(static_cast<double>((n - 1) * (n - 1) - m * m)) : 0.0;
      const double c = std::sqrt(static_cast<double>(n * n - m * m));
      const double P2 = n - 2 >= m ? P[WmmModel::index(n - 2, m)] : 0.0;
      const double dP2 = n - 2 >= m ? dP[WmmModel::index(n - 2, m)] : 0.0;
      P[i] = (a * cos_t * P[i1] - b * P2) / c;
      dP[i] = (a * (cos_t * dP[i1] - sin_t * P[i1]) - b * dP2) / c;
    }
  }
  // The pole's special case (the report's): P̆ₙ¹ / sin θ by the same recursion with sin θ taken
  // out, P̆₁¹/sin θ = 1, P̆₀¹ = 0.
  const bool at_pole = sin_t < 1e-10;
  std::vector<double> P1_over_sin(static_cast<std::size_t>(N) + 1, 0.0);
  if (at_pole && N >= 1) {
    P1_over_sin[1] = 1.0;
    for (int n = 2; n <= N; ++n) {
      const double b = n - 2 >= 1 ? std::sqrt(static_cast<double>((n - 1) * (n - 1) - 1)) : 0.0;
      P1_over_sin[static_cast<std::size_t>(n)] =
          ((2.0 * n - 1.0) * cos_t * P1_over_sin[static_cast<std::size_t>(n - 1)] -
           b * P1_over_sin[static_cast<std::size_t>(n - 2)]) /
          std::sqrt(static_cast<double>(n * n - 1));
    }
  }

  // 2. and 3. The coefficients at the date, and the sums.
  const double dt = decimal_year - model.epoch;
  double xp = 0.0;
  double yp = 0.0;
  double zp = 0.0;
  const double ratio = kReferenceRadius / r;
  double ratio_pow = ratio * ratio;  // (a_r/r)^(n+2) for n = 0
  for (int n = 1; n <= N; ++n) {
    ratio_pow *= ratio;
    for (int m = 0; m <= n; ++m) {
      const std::size_t i = WmmModel::index(n, m);
      const double g = model.g[i] + dt * model.g_dot[i];
      const double h = model.h[i] + dt * model.h_dot[i];
      const double cos_ml = std::cos(m * lambda);
      const double sin_ml = std::sin(m * lambda);
      const double gc = g * cos_ml + h * sin_ml;
      // dP/dφ' = −dP/dθ, so X' = −Σ … dP/dφ' = Σ … dP/dθ.
      xp += ratio_pow * gc * dP[i];
      zp -= (n + 1.0) * ratio_pow * gc * P[i];
      const double gs = g * sin_ml - h * cos_ml;
      if (at_pole) {
        if (m == 1) yp += ratio_pow * gs * P1_over_sin[static_cast<std::size_t>(n)];
      } else {
        yp += ratio_pow * m * gs * P[i];
      }
    }
  }
  if (!at_pole) yp /= sin_t;

  // 4. Back to the geodetic frame.
  const double psi = phi_c - phi;
  GeomagneticField f;
  f.x_nT = xp * std::cos(psi) - zp * std::sin(psi);
  f.y_nT = yp;
  f.z_nT = xp * std::sin(psi) + zp * std::cos(psi);
  // 5. The derived elements.
  f.h_nT = std::hypot(f.x_nT, f.y_nT);
  f.f_nT = std::hypot(f.h_nT, f.z_nT);
  f.inclination_deg = std::atan2(f.z_nT, f.h_nT) * kRadToDeg;
  f.declination_deg = std::atan2(f.y_nT, f.x_nT) * kRadToDeg;
  return f;
}

bool isLeapYear(int year) { return (year % 4 == 0 && year % 100 != 0) || year % 400 == 0; }

Result<double, std::string> decimalYearOfDate(int year, int month, int day) {
  if (year < 1 || year > 9999) {
    return Unexpected{"the year " + std::to_string(year) + " is not 1..9999"};
  }
  if (month < 1 || month > 12) {
    return Unexpected{"the month " + std::to_string(month) + " is not 1..12"};
  }
  static constexpr int kDays[] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  const bool leap = isLeapYear(year);
  const int in_month = kDays[month - 1] + (month == 2 && leap ? 1 : 0);
  if (day < 1 || day > in_month) {
    if (month == 2 && day == 29) {
      return Unexpected{std::to_string(year) + " is not a leap year: February has 28 days"};
    }
    return Unexpected{"the day " + std::to_string(day) + " is not 1.." + std::to_string(in_month) +
                      " (month " + std::to_string(month) + " of " + std::to_string(year) + ")"};
  }
  int day_of_year = day;
  for (int k = 1; k < month; ++k) day_of_year += kDays[k - 1] + (k == 2 && leap ? 1 : 0);
  return year + (day_of_year - 1) / (leap ? 366.0 : 365.0);
}

Result<double, std::string> parseWmmDate(std::string_view text) {
  const std::string quoted = "'" + std::string(text) + "'";
  auto digits = [](std::string_view s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  if (text.find('-') != std::string_view::npos) {
    // YYYY-MM-DD
    if (text.size() != 10 || text[4] != '-' || text[7] != '-' || !digits(text.substr(0, 4)) ||
        !digits(text.substr(5, 2)) || !digits(text.substr(8, 2))) {
      return Unexpected{quoted + " is not a date YYYY-MM-DD (e.g. 2026-03-15) nor a decimal year (e.g. 2026.2)"};
    }
    int y = 0;
    int m = 0;
    int d = 0;
    toInt(text.substr(0, 4), y);
    toInt(text.substr(5, 2), m);
    toInt(text.substr(8, 2), d);
    auto year = decimalYearOfDate(y, m, d);
    if (!year) return Unexpected{quoted + ": " + year.error()};
    return year.value();
  }
  double v = 0.0;
  if (!toDouble(text, v) || text.front() == '+') {
    return Unexpected{quoted + " is not a date YYYY-MM-DD (e.g. 2026-03-15) nor a decimal year (e.g. 2026.2)"};
  }
  if (v < 1.0 || v >= 10000.0) {
    return Unexpected{quoted + ": the decimal year is not in 1..9999"};
  }
  return v;
}

}  // namespace imucal
