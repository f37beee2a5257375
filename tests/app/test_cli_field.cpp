// End-to-end tests of the Earth's field on the command line (issue 20, item 7): `imucal field`
// against NOAA's WMM2025 test values (../shared/data/wmm, skipped where absent), its errors, and
// the field options (--field with units, --field-ned, --location, --date) of calibrate, demo,
// two-point and run.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_harness.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using imucal::test::Finished;
using imucal::test::writeFile;

const fs::path kWmmShared = IMUCAL_WMM_SHARED_DIR;

class CliField : public imucal::test::CliTest {
 protected:
  Json fieldJson(const std::vector<std::string>& extra) {
    std::vector<std::string> args{"field", "--json"};
    args.insert(args.end(), extra.begin(), extra.end());
    return runJsonAs<Json>(args);
  }
  /// A simulated lab tumble (the sim's field is 47.64 uT).
  void simulate(const fs::path& out) {
    const Finished r = run({"simulate", "--samples", "600", "--seed", "3", "--out", out.string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  double calibratedMagRadius(const std::vector<std::string>& field_args) {
    std::vector<std::string> args{"calibrate", file("s.csv").string(), "--sensor", "mag", "--method", "mle", "--json"};
    args.insert(args.end(), field_args.begin(), field_args.end());
    const Json j = runJsonAs<Json>(args);
    return j.at("mag").at("radius").get<double>();
  }
};

TEST_F(CliField, MatchesAllTwelveOfNoaasTestValuesAsJson) {
  const fs::path csv = kWmmShared / "WMM2025_TEST_VALUES.csv";
  if (!fs::exists(csv)) GTEST_SKIP() << csv << " not found (../shared/data/wmm is absent)";
  std::ifstream in(csv);
  std::string line;
  int rows = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line.rfind("year", 0) == 0) continue;
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 11U) << line;
    SCOPED_TRACE(line);
    // NOAA writes longitude 240 (0..360 east), as the command takes it.
    const double lon = v[3];
    char location[80];
    std::snprintf(location, sizeof location, "%.17g,%.17g,%.17g", v[2], lon, v[1]);
    char year[32];
    std::snprintf(year, sizeof year, "%.17g", v[0]);
    const Json j = fieldJson({"--location", location, "--date", year});
    ASSERT_TRUE(j.is_object());
    EXPECT_EQ(j.at("model"), "WMM-2025");
    EXPECT_EQ(j.at("within_validity"), true);
    EXPECT_DOUBLE_EQ(j.at("decimal_year").get<double>(), v[0]);
    EXPECT_NEAR(j.at("x_nT").get<double>(), v[4], 0.05);
    EXPECT_NEAR(j.at("y_nT").get<double>(), v[5], 0.05);
    EXPECT_NEAR(j.at("z_nT").get<double>(), v[6], 0.05);
    EXPECT_NEAR(j.at("h_nT").get<double>(), v[7], 0.05);
    EXPECT_NEAR(j.at("f_nT").get<double>(), v[8], 0.05);
    EXPECT_NEAR(j.at("inclination_deg").get<double>(), v[9], 0.005);
    EXPECT_NEAR(j.at("declination_deg").get<double>(), v[10], 0.005);
    ++rows;
  }
  EXPECT_EQ(rows, 12);
}

/// The text with every run of spaces made one.
std::string squeezed(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c != ' ' || out.empty() || out.back() != ' ') out += c;
  }
  return out;
}

TEST_F(CliField, TheTextNamesEveryComponentWithItsUnitAndTheModel) {
  const Finished r = run({"field", "--location", "0,120", "--date", "2025-01-01"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string out = squeezed(r.out);
  for (const char* s : {"WMM-2025 (released 11/13/2024, valid 2025.0 to 2030.0)", "on 2025.0000 (decimal year)",
                        "X (north)            39677.8 nT", "Y (east)              -109.6 nT",
                        "Z (down)           -10580.2 nT", "H (horizontal)      39677.9 nT",
                        "F (total)          41064.3 nT", "I (inclination)      -14.93 deg",
                        "D (declination)       -0.16 deg", "--field 41.064uT"}) {
    EXPECT_NE(out.find(squeezed(s)), std::string::npos) << "no '" << s << "' in:\n" << r.out;
  }
}

TEST_F(CliField, TheDefaultDateIsTodayUtc) {
  const Json j = fieldJson({"--location", "45,10"});
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  const int y = utc.tm_year + 1900;
  const bool leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
  const double today = y + utc.tm_yday / (leap ? 366.0 : 365.0);
  // A run across midnight UTC may see the next day.
  EXPECT_NEAR(j.at("decimal_year").get<double>(), today, 1.01 / 365.0);
}

TEST_F(CliField, OutsideTheValidityIsAnErrorOrWithForceAWarning) {
  const Finished e = run({"field", "--location", "36.99,-122.06", "--date", "2020-02-15"});
  EXPECT_EQ(e.exit_code, 2);
  EXPECT_NE(e.err.find("the date 2020.123 is outside WMM-2025's validity (2025.0 to 2030.0)"), std::string::npos) << e.err;
  EXPECT_NE(e.err.find("--force"), std::string::npos) << e.err;
  const Finished w = run({"field", "--location", "36.99,-122.06", "--date", "2020-02-15", "--force", "--json"});
  ASSERT_EQ(w.exit_code, 0) << w.err;
  EXPECT_NE(w.err.find("warning: the date 2020.123 is outside"), std::string::npos) << w.err;
  const Json j = Json::parse(w.out);
  EXPECT_EQ(j.at("within_validity"), false);
  EXPECT_EQ(run({"field", "--location", "0,0", "--date", "2030.5"}).exit_code, 2);
  EXPECT_EQ(run({"field", "--location", "0,0", "--date", "2030-01-01"}).exit_code, 0);  // 2030.0 is in
}

TEST_F(CliField, BadLocationsAndDatesAreUsageErrorsWithTheReason) {
  struct Case {
    std::vector<std::string> args;
    std::string reason;
  };
  const std::vector<Case> cases{
      {{"--location", "91,0"}, "the latitude 91 deg is not in -90..90"},
      {{"--location", "-90.5,0"}, "the latitude -90.5 deg is not in -90..90"},
      {{"--location", "0,360.5"}, "the longitude 360.5 deg is not in -180..360"},
      {{"--location", "0,-240"}, "the longitude -240 deg is not in -180..360"},
      {{"--location", "north,0"}, "the latitude 'north' is not a number"},
      {{"--location", "10"}, "expected LAT,LON or LAT,LON,HEIGHT_KM"},
      {{"--location", "10,20,300000"}, "the height 300000 km is not in -10..1000 km"},
      {{"--location", "10,20", "--date", "2027-02-29"}, "2027 is not a leap year"},
      {{"--location", "10,20", "--date", "2026-13-01"}, "the month 13 is not 1..12"},
      {{"--location", "10,20", "--date", "15/03/2026"}, "is not a date YYYY-MM-DD"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> args{"field"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const Finished r = run(args);
    EXPECT_EQ(r.exit_code, 2) << c.args[1];
    EXPECT_NE(r.err.find(c.reason), std::string::npos) << "no '" << c.reason << "' in: " << r.err;
  }
  // 2028 is a leap year.
  EXPECT_EQ(run({"field", "--location", "10,20", "--date", "2028-02-29"}).exit_code, 0);
}

TEST_F(CliField, ImucalWmmFileOverridesTheCoefficientsAndItsErrorsNameTheLine) {
  writeFile(file("bad.COF"), "    2025.0            WMM-2025     11/13/2024\n  1  0  -29351.8  0.0  12.0\n");
  const Finished bad = run({"field", "--location", "0,0", "--date", "2026"}, {"IMUCAL_WMM_FILE=" + file("bad.COF").string()});
  EXPECT_EQ(bad.exit_code, 1);  // the installation's fault, not the command line's
  EXPECT_NE(bad.err.find(file("bad.COF").string() + ":2: expected 'n m g h g_dot h_dot'"), std::string::npos) << bad.err;
  const Finished missing = run({"field", "--location", "0,0"}, {"IMUCAL_WMM_FILE=" + file("none.COF").string()});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("IMUCAL_WMM_FILE=" + file("none.COF").string() + ": no such file"), std::string::npos)
      << missing.err;
  // A name too long for the file system is "no such file" too, not an uncaught exception (abort, 134).
  const std::string long_name = file("x").string() + std::string(5000, 'y');
  const Finished too_long = run({"field", "--location", "0,0"}, {"IMUCAL_WMM_FILE=" + long_name});
  EXPECT_EQ(too_long.exit_code, 1) << too_long.err;
  EXPECT_NE(too_long.err.find(": no such file"), std::string::npos) << too_long.err;
  // A height that looks like metres is warned about (the field at 200 km is 9 % weaker).
  const Finished high = run({"field", "--location", "36.99,-122.06,200", "--date", "2026"});
  EXPECT_EQ(high.exit_code, 0) << high.err;
  EXPECT_NE(high.err.find("if you meant m, write 0.2"), std::string::npos) << high.err;
  // A dipole alone: at the equator on meridian 0, X = −g₁⁰ (a_r/a)³ exactly.
  writeFile(file("dipole.COF"), "2025.0 DIPOLE 01/01/2025\n1 0 -30000 0 0 0\n1 1 0 0 0 0\n");
  const Finished d = run({"field", "--location", "0,0", "--date", "2025", "--json"}, {"IMUCAL_WMM_FILE=" + file("dipole.COF").string()});
  ASSERT_EQ(d.exit_code, 0) << d.err;
  const Json j = Json::parse(d.out);
  EXPECT_EQ(j.at("model"), "DIPOLE");
  EXPECT_NEAR(j.at("x_nT").get<double>(), 30000.0 * std::pow(6371.2 / 6378.137, 3), 1e-6);
}

// --- The field options of the other commands ---------------------------------------------------

TEST_F(CliField, FieldTakesUnitsAndRefusesBareNanoteslaOrGauss) {
  ASSERT_NO_FATAL_FAILURE(simulate(file("s.csv")));
  EXPECT_DOUBLE_EQ(calibratedMagRadius({"--field", "47.8uT"}), 47.8);
  EXPECT_DOUBLE_EQ(calibratedMagRadius({"--field", "47.8\xC2\xB5T"}), 47.8);
  EXPECT_DOUBLE_EQ(calibratedMagRadius({"--field", "47835nT"}), 47.835);
  EXPECT_DOUBLE_EQ(calibratedMagRadius({"--field", "0.478G"}), 47.8);
  EXPECT_DOUBLE_EQ(calibratedMagRadius({"--field", "47.8"}), 47.8);  // bare: uT
  const std::vector<std::string> calibrate{"calibrate", file("s.csv").string(), "--sensor", "mag", "--method", "mle"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = calibrate;
    args.insert(args.end(), extra.begin(), extra.end());
    return run(args);
  };
  const Finished nt = with({"--field", "47835"});
  EXPECT_EQ(nt.exit_code, 2);
  EXPECT_NE(nt.err.find("if it is in nT, write 47835nT"), std::string::npos) << nt.err;
  const Finished gauss = with({"--field", "0.478"});
  EXPECT_EQ(gauss.exit_code, 2);
  EXPECT_NE(gauss.err.find("if it is in gauss, write 0.478G"), std::string::npos) << gauss.err;
  const Finished unit = with({"--field", "47.8mT"});
  EXPECT_EQ(unit.exit_code, 2);
  EXPECT_NE(unit.err.find("unknown unit 'mT'"), std::string::npos) << unit.err;
  EXPECT_EQ(with({"--field", "47.8uT", "--location", "0,0"}).exit_code, 2);  // one source only
  // demo and run use the same parser.
  const Finished demo = run({"demo", "--samples", "50", "--field", "47835"});
  EXPECT_EQ(demo.exit_code, 2);
  EXPECT_NE(demo.err.find("write 47835nT"), std::string::npos) << demo.err;
  const Finished rn = run({"run", "--field", "0.5"});
  EXPECT_EQ(rn.exit_code, 2);
  EXPECT_NE(rn.err.find("imucal run: --field 0.5: a bare number is uT"), std::string::npos) << rn.err;
}

TEST_F(CliField, FieldNedAndLocationGiveTheMagnitude) {
  ASSERT_NO_FATAL_FAILURE(simulate(file("s.csv")));
  const double lab_norm = std::sqrt(22825.7 * 22825.7 + 5393.9 * 5393.9 + 41690.9 * 41690.9) * 1e-3;
  EXPECT_NEAR(calibratedMagRadius({"--field-ned", "22825.7,5393.9,41690.9nT"}), lab_norm, 1e-12);
  EXPECT_NEAR(calibratedMagRadius({"--field-ned", "22.8257uT,5.3939uT,41.6909uT"}), lab_norm, 1e-12);
  EXPECT_NEAR(calibratedMagRadius({"--field-ned", "22.8257,5.3939,41.6909"}), lab_norm, 1e-12);
  const Json f = fieldJson({"--location", "36.9914,-122.0609,0.1", "--date", "2026-03-15"});
  EXPECT_NEAR(calibratedMagRadius({"--location", "36.9914,-122.0609,0.1", "--date", "2026-03-15"}),
              f.at("f_nT").get<double>() * 1e-3, 1e-9);
  const Finished old = run({"calibrate", file("s.csv").string(), "--sensor", "mag", "--method", "mle", "--location",
                            "36.99,-122.06", "--date", "2020-02-15"});
  EXPECT_EQ(old.exit_code, 2);
  EXPECT_NE(old.err.find("outside WMM-2025's validity"), std::string::npos) << old.err;
  EXPECT_GT(calibratedMagRadius({"--location", "36.99,-122.06", "--date", "2020-02-15", "--force"}), 40.0);
  const Finished mixed = run({"calibrate", file("s.csv").string(), "--field-ned", "22825.7nT,5.3939,41690.9nT"});
  EXPECT_EQ(mixed.exit_code, 2);
  EXPECT_NE(mixed.err.find("give a unit on every component, on none (uT), or once after the last"), std::string::npos)
      << mixed.err;
}

TEST_F(CliField, DemoAndCalibrateBothDefaultToFieldUnits) {
  ASSERT_NO_FATAL_FAILURE(simulate(file("s.csv")));
  const Finished c = run({"calibrate", file("s.csv").string(), "--sensor", "mag", "--method", "mle"});
  ASSERT_EQ(c.exit_code, 0) << c.err;
  const Finished d = run({"demo", "--samples", "300", "--method", "mle"});
  ASSERT_EQ(d.exit_code, 0) << d.err;
  const std::string unit = "mag: norm of the raw vectors in uT, of the corrected vectors in field units";
  EXPECT_NE(c.out.find(unit), std::string::npos) << c.out;
  EXPECT_NE(d.out.find(unit), std::string::npos) << d.out;
  const Finished du = run({"demo", "--samples", "300", "--method", "mle", "--field", "47.64uT"});
  ASSERT_EQ(du.exit_code, 0) << du.err;
  EXPECT_NE(du.out.find("of the corrected vectors in uT"), std::string::npos) << du.out;
}

/// A static capture: n rows of one field vector [µT] plus a small deterministic ripple.
void writeCapture(const fs::path& p, double mx, double my, double mz, int n) {
  std::ofstream out(p);
  out.precision(17);
  out << "mx,my,mz\n";
  for (int k = 0; k < n; ++k) {
    const double e = 0.01 * ((k % 5) - 2);
    out << mx + e << ',' << my - e << ',' << mz + e << '\n';
  }
}

TEST_F(CliField, TwoPointTakesTheReferenceWithItsUnitOrAComponentOfTheModel) {
  // Truth: the x axis reads offset 10 uT, scale 0.9 per uT of field along it.
  const Json f = fieldJson({"--location", "36.9914,-122.0609", "--date", "2026-03-15"});
  const double down_uT = f.at("z_nT").get<double>() * 1e-3;
  writeCapture(file("up.csv"), 10.0 + 0.9 * down_uT, 3.0, -2.0, 200);
  writeCapture(file("down.csv"), 10.0 - 0.9 * down_uT, 3.0, -2.0, 200);
  const std::vector<std::string> base{"two-point", file("up.csv").string(), file("down.csv").string(), "--sensor",
                                      "mag", "--axis", "x", "--json"};
  auto scaleWith = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    const Json j = runJsonAs<Json>(args);
    return j.is_object() ? j.at("scale").get<double>() : 0.0;
  };
  EXPECT_NEAR(scaleWith({"--location", "36.9914,-122.0609", "--date", "2026-03-15", "--component", "down"}), 0.9, 1e-9);
  char ref[200];
  std::snprintf(ref, sizeof ref, "%.17gnT", down_uT * 1e3);
  EXPECT_NEAR(scaleWith({"--reference", ref}), 0.9, 1e-9);
  std::snprintf(ref, sizeof ref, "%.17gG", down_uT * 1e-2);
  EXPECT_NEAR(scaleWith({"--reference", ref}), 0.9, 1e-9);
  std::snprintf(ref, sizeof ref, "%.17g,%.17g,%.17gnT", f.at("x_nT").get<double>(), f.at("y_nT").get<double>(),
                f.at("z_nT").get<double>());
  EXPECT_NEAR(scaleWith({"--field-ned", ref, "--component", "down"}), 0.9, 1e-9);

  std::vector<std::string> no_component = base;
  no_component.insert(no_component.end(), {"--location", "36.9914,-122.0609", "--date", "2026-03-15"});
  const Finished r = run(no_component);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--component north|east|down|horizontal|total"), std::string::npos) << r.err;
  char down_text[40];
  std::snprintf(down_text, sizeof down_text, "down %.3f", down_uT);
  EXPECT_NE(r.err.find(down_text), std::string::npos) << r.err;
  std::vector<std::string> bare = base;
  bare.insert(bare.end(), {"--reference", "41690.9"});
  const Finished b = run(bare);
  EXPECT_EQ(b.exit_code, 2);
  EXPECT_NE(b.err.find("write 41690.9nT"), std::string::npos) << b.err;
  const Finished none = run({"two-point", file("up.csv").string(), file("down.csv").string(), "--sensor", "mag", "--axis", "x"});
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.err.find("--reference VALUE with its unit"), std::string::npos) << none.err;
  const Finished accel = run({"two-point", file("up.csv").string(), file("down.csv").string(), "--sensor", "accel",
                              "--axis", "x", "--location", "0,0"});
  EXPECT_EQ(accel.exit_code, 2);
  EXPECT_NE(accel.err.find("are for --sensor mag"), std::string::npos) << accel.err;
}

}  // namespace
