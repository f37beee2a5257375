// End-to-end specifications of the lab's Part 3 (issue 20, item 4): `imucal fit2d` on any two
// columns, --truth, --json, --out, the least-squares vector, the warning of a short arc, and
// `imucal simulate --case ellipse2d --arc`. The simulated 2D sensor: centre (0.3, −0.2), scales
// (1.2, 0.8), R = 1, no rotation, σ = --noise·R per axis.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "cli_harness.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using RunResult = imucal::test::Finished;
using imucal::test::readFile;
using imucal::test::writeFile;

class Cli2d : public imucal::test::CliTest {
 protected:
  void simulate(std::size_t n, std::uint64_t seed, const std::string& out, const std::vector<std::string>& extra = {}) {
    std::vector<std::string> args{"simulate", "--case", "ellipse2d", "--samples", std::to_string(n), "--seed",
                                  std::to_string(seed), "--out", file(out).string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const RunResult r = run(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  Json fitJson(const std::vector<std::string>& args) {
    std::vector<std::string> a{"fit2d"};
    a.insert(a.end(), args.begin(), args.end());
    a.push_back("--json");
    return runJsonAs<Json>(a);
  }
  /// The data rows of a simulated file as "x,y" (and "t,x,y") lines.
  void writeTwoColumns(const std::string& from, const std::string& xy, const std::string& txy) {
    std::istringstream in(readFile(file(from)));
    std::string line;
    std::string a;
    std::string b;
    bool header = true;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      if (header) {  // t,mx,my,mz
        header = false;
        continue;
      }
      std::istringstream f(line);
      std::string t, x, y;
      std::getline(f, t, ',');
      std::getline(f, x, ',');
      std::getline(f, y, ',');
      a += x + "," + y + "\n";
      b += t + "," + x + "," + y + "\n";
    }
    writeFile(file(xy), a);
    writeFile(file(txy), b);
  }
};

// --- any two columns ------------------------------------------------------------------------

TEST_F(Cli2d, AnXyFileIsReadAsThePlanesTwoAxesWithAHeaderOrWithColumns) {
  ASSERT_NO_FATAL_FAILURE(simulate(500, 4, "e.csv"));
  writeTwoColumns("e.csv", "xy.csv", "txy.csv");
  writeFile(file("xy_header.csv"), "x,y\n" + readFile(file("xy.csv")));
  writeFile(file("mxmy_header.csv"), "t,mx,my\n" + readFile(file("txy.csv")));
  writeFile(file("axaz_header.csv"), "time,ax,az\n" + readFile(file("txy.csv")));
  const Json ref = fitJson({file("e.csv").string(), "--radius", "1"});
  const double x0 = ref["two_step"]["x0"].get<double>();
  const double b = ref["two_step"]["b"].get<double>();
  struct Case {
    std::vector<std::string> args;
    std::string columns;
  };
  const std::vector<Case> cases{{{file("xy.csv").string(), "--columns", "x,y"}, "x,y"},
                                {{file("xy_header.csv").string()}, "x,y"},
                                {{file("txy.csv").string(), "--columns", "t,mx,my"}, "mx,my"},
                                {{file("mxmy_header.csv").string()}, "mx,my"},
                                {{file("axaz_header.csv").string()}, "ax,az"}};
  for (const Case& c : cases) {
    std::vector<std::string> args = c.args;
    args.insert(args.end(), {"--radius", "1"});
    const Json j = fitJson(args);
    EXPECT_EQ(j["columns"], c.columns) << c.args[0];
    EXPECT_EQ(j["points"], 500) << c.args[0];
    // The same numbers as the three-column file (printed with 17 digits, read back exactly).
    EXPECT_DOUBLE_EQ(j["two_step"]["x0"].get<double>(), x0) << c.args[0];
    EXPECT_DOUBLE_EQ(j["two_step"]["b"].get<double>(), b) << c.args[0];
  }
  EXPECT_EQ(fitJson({file("axaz_header.csv").string(), "--radius", "1"})["plane"], "xz");
}

TEST_F(Cli2d, AHeaderlessTwoColumnFileWithoutColumnsIsRefusedNamingTheOption) {
  ASSERT_NO_FATAL_FAILURE(simulate(100, 4, "e.csv"));
  writeTwoColumns("e.csv", "xy.csv", "txy.csv");
  const RunResult r = run({"fit2d", file("xy.csv").string(), "--radius", "1"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--columns x,y"), std::string::npos) << r.err;
  // Only one axis of a sensor, or --plane against the file's two axes: refused, said.
  writeFile(file("one.csv"), "t,mx\n0,1\n");
  const RunResult one = run({"fit2d", file("one.csv").string(), "--radius", "1"});
  EXPECT_EQ(one.exit_code, 1);
  EXPECT_NE(one.err.find("only one mag axis"), std::string::npos) << one.err;
  writeFile(file("axaz.csv"), "t,ax,az\n" + readFile(file("txy.csv")));
  const RunResult plane = run({"fit2d", file("axaz.csv").string(), "--radius", "1", "--plane", "xy"});
  EXPECT_EQ(plane.exit_code, 1);
  EXPECT_NE(plane.err.find("--plane xy but the file holds only the xz axes"), std::string::npos) << plane.err;
}

// --- the least-squares vector, --json, --out, --truth ----------------------------------------

TEST_F(Cli2d, TheLeastSquaresVectorGivesTheExtractedParametersByTheLabsStepTwo) {
  ASSERT_NO_FATAL_FAILURE(simulate(1000, 5, "e.csv"));
  const Json j = fitJson({file("e.csv").string(), "--radius", "2"});
  const Json& f = j["two_step"];
  const double A = f["ls_vector"]["A"], B = f["ls_vector"]["B"], C = f["ls_vector"]["C"], D = f["ls_vector"]["D"];
  const double x0 = f["x0"], y0 = f["y0"], a = f["a"], b = f["b"];
  const double R = 2.0;
  // x² + A·y² + B·x + C·y + D = 0 is (x − x0)²/a² + (y − y0)²/b² = R² times a².
  EXPECT_NEAR(x0, -B / 2.0, 1e-12);
  EXPECT_NEAR(y0, -C / (2.0 * A), 1e-12);
  EXPECT_NEAR(a, std::sqrt(x0 * x0 + A * y0 * y0 - D) / R, 1e-12);
  EXPECT_NEAR(b, a / std::sqrt(A), 1e-12);
  EXPECT_NEAR(f["A2"][0][0].get<double>(), 1.0 / a, 1e-12);
  EXPECT_NEAR(f["A2"][1][1].get<double>(), 1.0 / b, 1e-12);
  EXPECT_EQ(f["A2"][0][1].get<double>(), 0.0);
  // The text says the same vector.
  const RunResult text = run({"fit2d", file("e.csv").string(), "--radius", "2"});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  char want[128];
  std::snprintf(want, sizeof want, "(A, B, C, D) = (%.6g, %.6g, %.6g, %.6g)", A, B, C, D);
  EXPECT_NE(text.out.find(want), std::string::npos) << want << "\n" << text.out;
}

TEST_F(Cli2d, TruthGivesTheRadiusAndTheErrorsAreWithinTheNoise) {
  constexpr std::size_t kN = 2000;
  constexpr double kSigma = 0.05;
  ASSERT_NO_FATAL_FAILURE(simulate(kN, 3, "e.csv", {"--truth", file("t.json").string()}));
  const RunResult r = run({"fit2d", file("e.csv").string(), "--truth", file("t.json").string(), "--json",
                           "--out", file("fit.json").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json j = Json::parse(r.out);
  EXPECT_EQ(j, Json::parse(readFile(file("fit.json"))));  // --out holds what --json prints
  EXPECT_EQ(j["radius"], 1.0);
  EXPECT_EQ(j["truth"]["a"], 1.2);
  // Tolerances as in test_cli.cpp's CliFit2d: centre 5·1.3·σ·√(2/N), semi-axes that plus the
  // algebraic fit's O(σ²) shrinkage 6σ²/b.
  const double tol_centre = 5.0 * 1.3 * kSigma * std::sqrt(2.0 / double(kN));
  const double tol_axis = tol_centre + 6.0 * kSigma * kSigma / 0.8;
  const Json& e = j["two_step"]["error"];
  EXPECT_LT(std::abs(e["x0"].get<double>()), tol_centre) << e;
  EXPECT_LT(std::abs(e["y0"].get<double>()), tol_centre) << e;
  EXPECT_LT(std::abs(e["a"].get<double>()), tol_axis) << e;
  EXPECT_LT(std::abs(e["b"].get<double>()), tol_axis) << e;
  EXPECT_NEAR(j["two_step"]["x0"].get<double>() - 0.3, e["x0"].get<double>(), 1e-12);
  const Json& c = j["conic"]["error"];
  EXPECT_LT(std::abs(c["centre"][0].get<double>()), tol_centre) << c;
  EXPECT_LT(std::abs(c["semi_axes"][1].get<double>()), tol_axis) << c;
  // The least-squares std of a centre coordinate is about σ·√(2/N) (0.0016): within a factor 2.
  const double sd = kSigma * std::sqrt(2.0 / double(kN));
  EXPECT_GT(j["two_step"]["std"]["x0"].get<double>(), 0.5 * sd);
  EXPECT_LT(j["two_step"]["std"]["x0"].get<double>(), 2.0 * sd);
}

TEST_F(Cli2d, WithoutRadiusOrTruthTheUsageErrorNamesBoth) {
  ASSERT_NO_FATAL_FAILURE(simulate(100, 1, "e.csv"));
  const RunResult r = run({"fit2d", file("e.csv").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--radius is required"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--truth"), std::string::npos) << r.err;
}

// --- the determinacy check ---------------------------------------------------------------------

TEST_F(Cli2d, AFullCircleIsDeterminedWithoutWarning) {
  ASSERT_NO_FATAL_FAILURE(simulate(1000, 6, "e.csv", {"--noise", "0.01"}));
  const RunResult r = run({"fit2d", file("e.csv").string(), "--radius", "1", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  const Json j = Json::parse(r.out);
  EXPECT_TRUE(j["two_step"]["determined"].get<bool>());
  EXPECT_TRUE(j["conic"]["determined"].get<bool>());
  // 1000 points: the largest gap of 1000 uniform angles is about 2π·ln(1000)/1000 (2.5 deg).
  EXPECT_GT(j["two_step"]["arc_deg"].get<double>(), 350.0);
  EXPECT_TRUE(j["warnings"].empty());
}

TEST_F(Cli2d, AQuarterArcWarnsNamingTheArcItCovers) {
  // A quarter turn with 1 % noise: both fits return an ellipse (the two-step one several hundredths off
  // in the centre); nothing said it was not determined by the points.
  ASSERT_NO_FATAL_FAILURE(simulate(1000, 6, "e.csv", {"--noise", "0.01", "--arc", "90"}));
  const RunResult r = run({"fit2d", file("e.csv").string(), "--radius", "1", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json j = Json::parse(r.out);
  EXPECT_FALSE(j["two_step"]["determined"].get<bool>());
  EXPECT_FALSE(j["conic"]["determined"].get<bool>());
  const double arc = j["two_step"]["arc_deg"];
  EXPECT_GT(arc, 80.0);
  EXPECT_LT(arc, 100.0);
  const std::string want = "two-step least squares: the points cover only " + std::to_string(std::lround(arc)) + " deg";
  EXPECT_NE(r.err.find(want), std::string::npos) << want << "\n" << r.err;
  EXPECT_NE(r.err.find("turn the sensor through a full circle"), std::string::npos) << r.err;
  EXPECT_EQ(j["warnings"].size(), 2U) << j["warnings"];
  // --out of such a fit: nothing written over a good file, exit 1, unless --force.
  ASSERT_NO_FATAL_FAILURE(simulate(1000, 6, "full.csv", {"--noise", "0.01"}));
  ASSERT_EQ(run({"fit2d", file("full.csv").string(), "--radius", "1", "--out", file("good.json").string()}).exit_code, 0);
  const std::string good = readFile(file("good.json"));
  const RunResult o = run({"fit2d", file("e.csv").string(), "--radius", "1", "--out", file("good.json").string()});
  EXPECT_EQ(o.exit_code, 1) << o.err;
  EXPECT_NE(o.err.find("not writing " + file("good.json").string() + ": the points do not determine the ellipse"),
            std::string::npos) << o.err;
  EXPECT_EQ(readFile(file("good.json")), good);
  const RunResult forced =
      run({"fit2d", file("e.csv").string(), "--radius", "1", "--out", file("good.json").string(), "--force"});
  EXPECT_EQ(forced.exit_code, 0) << forced.err;
  EXPECT_NE(readFile(file("good.json")), good);
}

// --- simulate --arc ------------------------------------------------------------------------

TEST_F(Cli2d, SimulateArcKeepsThePointsOnTheirArcAndIsSeeded) {
  ASSERT_NO_FATAL_FAILURE(simulate(400, 9, "a.csv", {"--arc", "120", "--noise", "0", "--truth", file("t.json").string()}));
  ASSERT_NO_FATAL_FAILURE(simulate(400, 9, "b.csv", {"--arc", "120", "--noise", "0"}));
  ASSERT_NO_FATAL_FAILURE(simulate(400, 10, "c.csv", {"--arc", "120", "--noise", "0"}));
  EXPECT_EQ(readFile(file("a.csv")), readFile(file("b.csv")));
  EXPECT_NE(readFile(file("a.csv")), readFile(file("c.csv")));
  const Json t = Json::parse(readFile(file("t.json")));
  EXPECT_EQ(t["ellipse2d"]["arc_deg"], 120.0);
  // φ = atan2((y − y0)/b, (x − x0)/a) in [0, 120] deg for every point, and the arc filled.
  std::istringstream in(readFile(file("a.csv")));
  std::string line;
  double lo = 1e9;
  double hi = -1e9;
  int n = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line[0] == 't') continue;
    double tt = 0, x = 0, y = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf", &tt, &x, &y), 3) << line;
    const double phi = std::atan2((y + 0.2) / 0.8, (x - 0.3) / 1.2) * 180.0 / std::numbers::pi;
    lo = std::min(lo, phi);
    hi = std::max(hi, phi);
    ++n;
  }
  EXPECT_EQ(n, 400);
  EXPECT_GE(lo, -1e-9);
  EXPECT_LE(hi, 120.0 + 1e-9);
  EXPECT_LT(lo, 3.0);  // 400 uniform points: a gap of 3 deg at either end has probability ~e^-10
  EXPECT_GT(hi, 117.0);
  const RunResult bad = run({"simulate", "--case", "lab", "--arc", "90", "--out", file("l.csv").string()});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("not used with --case lab: --arc"), std::string::npos) << bad.err;
}

// --- report ---------------------------------------------------------------------------------

/// The columns of a report CSV by name (`#` lines skipped, the first other line the header).
std::map<std::string, std::vector<double>> readColumns(const std::string& text) {
  std::map<std::string, std::vector<double>> cols;
  std::vector<std::string> names;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream f(line);
    std::string cell;
    std::vector<std::string> cells;
    while (std::getline(f, cell, ',')) cells.push_back(cell);
    if (names.empty()) {
      names = cells;
      continue;
    }
    for (std::size_t k = 0; k < names.size() && k < cells.size(); ++k) cols[names[k]].push_back(std::stod(cells[k]));
  }
  return cols;
}

double mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / static_cast<double>(v.size());
}

TEST_F(Cli2d, ReportOfA2dFileDrawsThePointsAndTheNormBeforeAndAfter) {
  // It drew one empty panel and exited 0.
  ASSERT_NO_FATAL_FAILURE(simulate(600, 2, "e.csv"));
  writeTwoColumns("e.csv", "xy.csv", "txy.csv");
  writeFile(file("xy_header.csv"), "x,y\n" + readFile(file("xy.csv")));
  const RunResult r = run({"report", file("e.csv").string(), "--out", file("rep").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json m = Json::parse(readFile(file("rep/report.json")));
  std::vector<std::string> names;
  for (const Json& f : m["figures"]) names.push_back(f["name"]);
  EXPECT_EQ(names, (std::vector<std::string>{"points_2d", "norm_2d"}));
  for (const char* png : {"rep/points_2d.png", "rep/norm_2d.png"}) EXPECT_GT(fs::file_size(file(png)), 1000U) << png;
  // σ = 0.05 at R = 1: the corrected norms average 1 within a few σ/√N, the raw ones spread with the ellipse.
  auto n = readColumns(readFile(file("rep/norm_2d.csv")));
  ASSERT_EQ(n["two_step_norm"].size(), 600U);
  EXPECT_NEAR(mean(n["two_step_norm"]), 1.0, 0.01);
  EXPECT_NEAR(mean(n["conic_norm"]), 1.0, 0.01);
  auto p = readColumns(readFile(file("rep/points_2d.csv")));
  ASSERT_EQ(p["two_step_x"].size(), 600U);
  double max_dev = 0.0;
  for (std::size_t i = 0; i < 600; ++i) {
    max_dev = std::max(max_dev, std::abs(std::hypot(p["two_step_x"][i], p["two_step_y"][i]) - n["two_step_norm"][i]));
  }
  EXPECT_LT(max_dev, 1e-6);  // the two figures plot the same correction
  // The raw panel spans the same length on both axes (so the ellipse shows its shape and the circle
  // is round), and that span holds every raw point and the circle of radius R = 1.
  {
    const std::string gp = readFile(file("rep/points_2d.gp"));
    double range[2][2] = {};
    for (int k = 0; k < 2; ++k) {
      const std::string key = std::string("set ") + (k == 0 ? "x" : "y") + "range [";
      const std::size_t at = gp.find(key);
      ASSERT_NE(at, std::string::npos) << key;
      ASSERT_EQ(std::sscanf(gp.c_str() + at + key.size(), "%lf:%lf", &range[k][0], &range[k][1]), 2) << key;
    }
    EXPECT_NEAR(range[0][1] - range[0][0], range[1][1] - range[1][0], 1e-9);
    const auto& xs = p["mx_uT"];
    ASSERT_EQ(xs.size(), 600U);
    for (double x : xs) EXPECT_TRUE(x > range[0][0] && x < range[0][1]) << x;
    for (int k = 0; k < 2; ++k) EXPECT_TRUE(range[k][0] < -1.0 && range[k][1] > 1.0);
  }
  // An x,y file with --radius 2: the circle and the corrected norms at 2.
  const RunResult r2 = run({"report", file("xy_header.csv").string(), "--radius", "2", "--out", file("rep2").string()});
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  auto n2 = readColumns(readFile(file("rep2/norm_2d.csv")));
  EXPECT_NEAR(mean(n2["two_step_norm"]), 2.0, 0.02);
  EXPECT_NE(readFile(file("rep2/points_2d.gp")).find("2*cos(t), 2*sin(t)"), std::string::npos);
}

}  // namespace
