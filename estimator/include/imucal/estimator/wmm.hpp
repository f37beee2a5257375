#pragma once
/// The World Magnetic Model (WMM, NOAA NCEI and the British Geological Survey): the Earth's main
/// field as a spherical-harmonic expansion of degree 12 with a linear secular variation. Pure
/// math, no I/O: the coefficient file's text is given as a string (the app finds the file).
///
/// Implemented from the equations of the WMM technical report (Chulliat et al., "The US/UK World
/// Magnetic Model for 2025-2030: Technical Report", NOAA NCEI), in the same steps:
///  1. geodetic (WGS-84: a = 6378.137 km, f = 1/298.257223563) latitude φ, longitude λ and height
///     h above the ellipsoid to geocentric spherical coordinates: with e² = f(2 − f) and
///     R_c = a / √(1 − e² sin²φ),   p = (R_c + h) cos φ,   z = (R_c (1 − e²) + h) sin φ,
///     r = √(p² + z²),   φ' = asin(z / r);
///  2. the Gauss coefficients at time t (decimal year): g(t) = g(t0) + (t − t0) ġ, same for h;
///  3. the field in the geocentric frame, with the reference radius a_r = 6371.2 km and the
///     Schmidt semi-normalised associated Legendre functions P̆ₙᵐ(sin φ') (no Condon-Shortley phase):
///     X' = −Σₙ (a_r/r)ⁿ⁺² Σₘ (gₙᵐ cos mλ + hₙᵐ sin mλ) dP̆ₙᵐ(sin φ')/dφ'
///     Y' = 1/cos φ' · Σₙ (a_r/r)ⁿ⁺² Σₘ m (gₙᵐ sin mλ − hₙᵐ cos mλ) P̆ₙᵐ(sin φ')
///     Z' = −Σₙ (n + 1)(a_r/r)ⁿ⁺² Σₘ (gₙᵐ cos mλ + hₙᵐ sin mλ) P̆ₙᵐ(sin φ');
///     at a geographic pole (cos φ' = 0) Y' is the limit, in which only the m = 1 terms remain:
///     Y' = Σₙ (a_r/r)ⁿ⁺² (gₙ¹ sin λ − hₙ¹ cos λ) · lim P̆ₙ¹/cos φ' (the report's special case);
///  4. rotated back to the geodetic north-east-down frame by the angle φ' − φ:
///     X = X' cos(φ' − φ) − Z' sin(φ' − φ),   Y = Y',   Z = X' sin(φ' − φ) + Z' cos(φ' − φ);
///  5. H = √(X² + Y²), F = √(H² + Z²), I = atan2(Z, H), D = atan2(Y, X).
/// The Legendre functions come from the standard recursions in the colatitude θ = 90° − φ':
///     P̆₀⁰ = 1,  P̆₁¹ = sin θ,  P̆ₙⁿ = √((2n − 1)/(2n)) sin θ P̆ₙ₋₁ⁿ⁻¹ (n ≥ 2),
///     P̆ₙᵐ = ((2n − 1) cos θ P̆ₙ₋₁ᵐ − √((n − 1)² − m²) P̆ₙ₋₂ᵐ) / √(n² − m²)   (n > m),
/// and their derivatives in θ by differentiating the same recursions.
#include <imucal/estimator/result.hpp>

#include <string>
#include <string_view>
#include <vector>

namespace imucal {

/// A model's coefficients, as read from a WMM .COF file.
struct WmmModel {
  std::string name;          ///< e.g. "WMM-2025" (the header's second word)
  std::string release_date;  ///< the header's third word, as written (e.g. "11/13/2024")
  double epoch = 0.0;        ///< t0 [decimal year]; the model is valid in [epoch, epoch + 5]
  int max_degree = 0;        ///< N (12 for the WMM)
  /// Indexed by n (n + 1)/2 + m, for 0 ≤ m ≤ n ≤ N (the n = 0 entries are 0).
  std::vector<double> g, h;         ///< Gauss coefficients at t0 [nT]
  std::vector<double> g_dot, h_dot; ///< secular variation [nT per year]

  [[nodiscard]] double validFrom() const { return epoch; }         ///< [decimal year]
  [[nodiscard]] double validUntil() const { return epoch + 5.0; }  ///< [decimal year]
  [[nodiscard]] static std::size_t index(int n, int m) {
    return static_cast<std::size_t>(n * (n + 1) / 2 + m);
  }
};

/// Parses the text of a WMM coefficient file: a header line `epoch name release-date`, then one
/// line `n m g h g_dot h_dot` per degree n ≥ 1 and order 0 ≤ m ≤ n, ended by a line of 9s (or
/// the end of the text). Every (n, m) up to the highest degree must appear exactly once. Errors
/// name `where` (the file) and the line, e.g. "WMM.COF:5: order m = 3 is above the degree n = 2".
[[nodiscard]] Result<WmmModel, std::string> parseWmmCoefficients(std::string_view text,
                                                                 std::string_view where);

/// The main field at one place and time, in the geodetic north-east-down frame.
struct GeomagneticField {
  double x_nT = 0.0;  ///< north component X [nT]
  double y_nT = 0.0;  ///< east component Y [nT]
  double z_nT = 0.0;  ///< down component Z [nT]
  double h_nT = 0.0;  ///< horizontal intensity H = √(X² + Y²) [nT]
  double f_nT = 0.0;  ///< total intensity F = √(H² + Z²) [nT]
  double inclination_deg = 0.0;  ///< I, positive down [deg]
  double declination_deg = 0.0;  ///< D, positive east of geographic north [deg]
};

/// Evaluates the model at geodetic latitude [deg, −90..90], longitude [deg, east positive] and
/// height above the WGS-84 ellipsoid [km] at `decimal_year` (secular variation from the epoch;
/// no validity check here: the caller decides what to do outside validFrom()..validUntil()).
/// Finite everywhere, the geographic poles included.
[[nodiscard]] GeomagneticField evaluateWmm(const WmmModel& model, double latitude_deg,
                                           double longitude_deg, double height_km,
                                           double decimal_year);

/// Whether `year` is a Gregorian leap year.
[[nodiscard]] bool isLeapYear(int year);

/// The decimal year of a calendar date at 00:00 UTC, as the WMM counts it: year + (day of the
/// year − 1) / (days in the year); 2025-01-01 → 2025.0, 2024-12-31 → 2024 + 365/366.
/// Errors name the bad part: "month 13 is not 1..12", "2027-02-29: 2027 has no 29 February".
[[nodiscard]] Result<double, std::string> decimalYearOfDate(int year, int month, int day);

/// Parses a date for the model: `YYYY-MM-DD` (see decimalYearOfDate) or a decimal year such as
/// `2027.5`. Errors say what was expected.
[[nodiscard]] Result<double, std::string> parseWmmDate(std::string_view text);

}  // namespace imucal
