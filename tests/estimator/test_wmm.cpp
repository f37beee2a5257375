// Specifications of the World Magnetic Model (estimator/wmm.hpp): NOAA's published test values,
// the poles, the coefficient file's errors and the decimal year. NOAA's files are in
// ../shared/data/wmm (IMUCAL_WMM_SHARED_DIR); the tests that need them skip where it is absent.
// The shipped copy is data/wmm/WMM2025.COF of this tree (IMUCAL_SOURCE_DIR).
#include <imucal/estimator/wmm.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace imucal {
namespace {

const std::filesystem::path kShipped = std::filesystem::path(IMUCAL_SOURCE_DIR) / "data/wmm/WMM2025.COF";
const std::filesystem::path kShared = IMUCAL_WMM_SHARED_DIR;

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

WmmModel shippedModel() {
  auto m = parseWmmCoefficients(slurp(kShipped), kShipped.string());
  EXPECT_TRUE(m.ok()) << (m.ok() ? "" : m.error());
  return m.ok() ? m.value() : WmmModel{};
}

struct TestRow {
  double year, height_km, lat, lon, x, y, z, h, f, i, d;
};

std::vector<TestRow> noaaRows(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  std::vector<TestRow> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line.rfind("year", 0) == 0) continue;
    TestRow r{};
    char c = 0;
    std::istringstream is(line);
    is >> r.year >> c >> r.height_km >> c >> r.lat >> c >> r.lon >> c >> r.x >> c >> r.y >> c >> r.z >> c >>
        r.h >> c >> r.f >> c >> r.i >> c >> r.d;
    EXPECT_FALSE(is.fail()) << csv << ": cannot read '" << line << "'";
    rows.push_back(r);
  }
  return rows;
}

// NOAA's values are rounded to 0.1 nT and 0.01 deg: a right implementation is within half of that.
constexpr double kTolNt = 0.05;
constexpr double kTolDeg = 0.005;

TEST(Wmm2025, MatchesAllTwelveOfNoaasTestValues) {
  const auto csv = kShared / "WMM2025_TEST_VALUES.csv";
  if (!std::filesystem::exists(csv)) GTEST_SKIP() << csv << " not found (../shared/data/wmm is absent)";
  const WmmModel model = shippedModel();
  const std::vector<TestRow> rows = noaaRows(csv);
  ASSERT_EQ(rows.size(), 12U);
  for (const TestRow& r : rows) {
    SCOPED_TRACE("year " + std::to_string(r.year) + ", h " + std::to_string(r.height_km) + " km, lat " +
                 std::to_string(r.lat) + ", lon " + std::to_string(r.lon));
    const GeomagneticField f = evaluateWmm(model, r.lat, r.lon, r.height_km, r.year);
    EXPECT_NEAR(f.x_nT, r.x, kTolNt);
    EXPECT_NEAR(f.y_nT, r.y, kTolNt);
    EXPECT_NEAR(f.z_nT, r.z, kTolNt);
    EXPECT_NEAR(f.h_nT, r.h, kTolNt);
    EXPECT_NEAR(f.f_nT, r.f, kTolNt);
    EXPECT_NEAR(f.inclination_deg, r.i, kTolDeg);
    EXPECT_NEAR(f.declination_deg, r.d, kTolDeg);
  }
}

TEST(Wmm2025, TheShippedCopyIsByteForByteNoaasFile) {
  const auto noaa = kShared / "WMM2025.COF";
  if (!std::filesystem::exists(noaa)) GTEST_SKIP() << noaa << " not found (../shared/data/wmm is absent)";
  const std::string shipped = slurp(kShipped);
  ASSERT_FALSE(shipped.empty()) << kShipped;
  EXPECT_TRUE(shipped == slurp(noaa)) << kShipped << " differs from " << noaa;
}

TEST(Wmm2025, TheHeaderGivesTheNameEpochAndValidity) {
  const WmmModel m = shippedModel();
  EXPECT_EQ(m.name, "WMM-2025");
  EXPECT_EQ(m.release_date, "11/13/2024");
  EXPECT_EQ(m.max_degree, 12);
  EXPECT_DOUBLE_EQ(m.validFrom(), 2025.0);
  EXPECT_DOUBLE_EQ(m.validUntil(), 2030.0);
  EXPECT_DOUBLE_EQ(m.g[WmmModel::index(1, 0)], -29351.8);
  EXPECT_DOUBLE_EQ(m.h_dot[WmmModel::index(1, 1)], -21.5);
}

TEST(Wmm2025, IsFiniteAtThePolesAndContinuousWithTheirNeighbourhood) {
  // At a pole the east component needs the limit of P̆ₙ¹/cos φ' (the report's special case):
  // the pole's value must agree with a point 1e-7 deg (about 1 cm) away on the same meridian,
  // where the general formula applies, to far better than the field's change over 1 cm.
  const WmmModel m = shippedModel();
  for (const double lat : {90.0, -90.0}) {
    for (const double lon : {0.0, 45.0, -120.0}) {
      SCOPED_TRACE("lat " + std::to_string(lat) + ", lon " + std::to_string(lon));
      const GeomagneticField pole = evaluateWmm(m, lat, lon, 0.0, 2026.0);
      const double near_lat = lat > 0 ? lat - 1e-7 : lat + 1e-7;
      const GeomagneticField near = evaluateWmm(m, near_lat, lon, 0.0, 2026.0);
      for (double v : {pole.x_nT, pole.y_nT, pole.z_nT, pole.h_nT, pole.f_nT, pole.inclination_deg,
                       pole.declination_deg}) {
        EXPECT_TRUE(std::isfinite(v));
      }
      EXPECT_NEAR(pole.x_nT, near.x_nT, 0.01);
      EXPECT_NEAR(pole.y_nT, near.y_nT, 0.01);
      EXPECT_NEAR(pole.z_nT, near.z_nT, 0.01);
      EXPECT_GT(std::abs(pole.y_nT), 100.0);  // the east component is not lost at the pole
    }
  }
}

TEST(Wmm2025, SecularVariationIsLinearInTime) {
  // The coefficients vary linearly, so the field does too: the midpoint's field is the mean.
  const WmmModel m = shippedModel();
  const GeomagneticField a = evaluateWmm(m, 36.99, -122.06, 0.1, 2025.0);
  const GeomagneticField b = evaluateWmm(m, 36.99, -122.06, 0.1, 2029.0);
  const GeomagneticField mid = evaluateWmm(m, 36.99, -122.06, 0.1, 2027.0);
  EXPECT_NEAR(mid.x_nT, 0.5 * (a.x_nT + b.x_nT), 1e-6);
  EXPECT_NEAR(mid.z_nT, 0.5 * (a.z_nT + b.z_nT), 1e-6);
  EXPECT_GT(std::abs(b.f_nT - a.f_nT), 10.0);  // it does vary: tens of nT in four years
}

// --- The coefficient file's errors -------------------------------------------------------------

std::string errorOf(const std::string& text) {
  auto m = parseWmmCoefficients(text, "T.COF");
  EXPECT_FALSE(m.ok());
  return m.ok() ? std::string() : m.error();
}

TEST(WmmCoefficients, ErrorsNameTheFileAndLine) {
  const std::string header = "    2025.0            WMM-2025     11/13/2024\n";
  EXPECT_EQ(errorOf(""), "T.COF: empty: no header line and no coefficients");
  EXPECT_NE(errorOf("1 0 -29351.8 0.0 12.0 0.0\n").find("T.COF:1: expected the header"), std::string::npos);
  EXPECT_EQ(errorOf(header + "  1  0  -29351.8       0.0       12.0\n"),
            "T.COF:2: expected 'n m g h g_dot h_dot' (6 numbers), found 5 fields: '  1  0  -29351.8       0.0       12.0'");
  EXPECT_EQ(errorOf(header + "1 0 -29351.8 0 12 0\n1 1 x 4545.4 9.7 -21.5\n"),
            "T.COF:3: the coefficient g 'x' is not a finite number");
  EXPECT_EQ(errorOf(header + "1 2 1 1 1 1\n"), "T.COF:2: the order m = 2 is above the degree n = 1");
  EXPECT_EQ(errorOf(header + "1 0 1 0 0 0\n1 0 1 0 0 0\n"), "T.COF:3: n = 1, m = 0 appears twice");
  EXPECT_EQ(errorOf(header + "1 0 1 0 0 0\n"),
            "T.COF: the coefficients of n = 1, m = 1 are missing (the file goes up to degree 1)");
  EXPECT_EQ(errorOf(header + "999999999\n"), "T.COF: no coefficient lines after the header");
  EXPECT_EQ(errorOf(header + "0 0 1 0 0 0\n"), "T.COF:2: the degree n '0' is not an integer in 1..133");
}

TEST(WmmCoefficients, ReadsCrlfAndStopsAtTheNines) {
  const std::string text = "2025.0 TEST 01/01/2025\r\n1 0 -30000 0 10 0\r\n1 1 -1500 4500 10 -20\r\n"
                           "99999999\r\nthis is after the end\r\n";
  auto m = parseWmmCoefficients(text, "T.COF");
  ASSERT_TRUE(m.ok()) << m.error();
  EXPECT_EQ(m->max_degree, 1);
  EXPECT_DOUBLE_EQ(m->h[WmmModel::index(1, 1)], 4500.0);
  // A dipole field at the equator of longitude 0: Z' = −2 (a_r/r)³ g₁⁰ sin φ' = 0 there; X' = −g₁⁰.
  const GeomagneticField f = evaluateWmm(m.value(), 0.0, 0.0, 0.0, 2025.0);
  const double ratio3 = std::pow(6371.2 / 6378.137, 3);
  EXPECT_NEAR(f.x_nT, 30000.0 * ratio3, 1e-6);                       // −g₁⁰ dP₁⁰/dθ; dP₁¹/dθ = 0 at θ = 90°
  EXPECT_NEAR(f.z_nT, -2.0 * ratio3 * -1500.0, 1e-6);                // −2 (a/r)³ g₁¹ cos λ sin θ
  EXPECT_NEAR(f.y_nT, ratio3 * -4500.0, 1e-6);                       // (a/r)³ (g₁¹ sin λ − h₁¹ cos λ)
}

// --- Dates -----------------------------------------------------------------------------------

TEST(WmmDate, CalendarDatesAreTheDayOfTheYearOverTheDaysInTheYear) {
  EXPECT_DOUBLE_EQ(parseWmmDate("2025-01-01").value(), 2025.0);
  EXPECT_DOUBLE_EQ(parseWmmDate("2025-12-31").value(), 2025.0 + 364.0 / 365.0);
  EXPECT_DOUBLE_EQ(parseWmmDate("2024-12-31").value(), 2024.0 + 365.0 / 366.0);  // leap year
  EXPECT_DOUBLE_EQ(parseWmmDate("2028-03-01").value(), 2028.0 + 60.0 / 366.0);   // after 29 Feb
  EXPECT_DOUBLE_EQ(parseWmmDate("2027-03-01").value(), 2027.0 + 59.0 / 365.0);
  EXPECT_DOUBLE_EQ(parseWmmDate("2028-02-29").value(), 2028.0 + 59.0 / 366.0);
  EXPECT_DOUBLE_EQ(parseWmmDate("2000-02-29").value(), 2000.0 + 59.0 / 366.0);  // 400 divides 2000
  EXPECT_DOUBLE_EQ(parseWmmDate("2027.5").value(), 2027.5);
  EXPECT_DOUBLE_EQ(parseWmmDate("2026").value(), 2026.0);
  EXPECT_TRUE(isLeapYear(2024));
  EXPECT_FALSE(isLeapYear(2100));
  EXPECT_TRUE(isLeapYear(2000));
  EXPECT_FALSE(isLeapYear(2027));
}

TEST(WmmDate, MalformedDatesSayWhatIsWrong) {
  EXPECT_EQ(parseWmmDate("2027-02-29").error(), "'2027-02-29': 2027 is not a leap year: February has 28 days");
  EXPECT_EQ(parseWmmDate("2100-02-29").error(), "'2100-02-29': 2100 is not a leap year: February has 28 days");
  EXPECT_EQ(parseWmmDate("2026-13-01").error(), "'2026-13-01': the month 13 is not 1..12");
  EXPECT_EQ(parseWmmDate("2026-04-31").error(), "'2026-04-31': the day 31 is not 1..30 (month 4 of 2026)");
  EXPECT_EQ(parseWmmDate("2026-00-10").error(), "'2026-00-10': the month 0 is not 1..12");
  const std::string expected = " is not a date YYYY-MM-DD (e.g. 2026-03-15) nor a decimal year (e.g. 2026.2)";
  EXPECT_EQ(parseWmmDate("2026-1-5").error(), "'2026-1-5'" + expected);
  EXPECT_EQ(parseWmmDate("yesterday").error(), "'yesterday'" + expected);
  EXPECT_EQ(parseWmmDate("").error(), "''" + expected);
  EXPECT_EQ(parseWmmDate("nan").error(), "'nan'" + expected);
  EXPECT_EQ(parseWmmDate("2026.5x").error(), "'2026.5x'" + expected);
  EXPECT_EQ(parseWmmDate("-5").error(), "'-5'" + expected);
}

}  // namespace
}  // namespace imucal
