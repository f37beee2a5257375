// Issue 20 end to end: calibrate's coverage of every batch method and the warning of a weak fit
// (naive and lab always give the lab's numbers; --out of a weak fit needs --force), --split,
// the lab's Part 7 check with --truth and --show-matrices, and --out checked before the work.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cli_harness.hpp"
#include "real_data.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using imucal::test::readFile;

class CliCalibrate : public imucal::test::CliTest {
 protected:
  void head(const fs::path& in, const fs::path& out, int rows) { imucal::test::copyHeadRows(in, out, rows); }
  void tail(const fs::path& in, const fs::path& out, int skip) { imucal::test::copyTailRows(in, out, skip); }
};

// --- coverage and the warning of a weak fit ------------------------------------------------------

TEST_F(CliCalibrate, CkexplorersFirstHalfWarnsThatNaiveAndLabNeverSeeMinusX) {
  // The first half of ckexplorer's acc_log never reaches −x (online: 35 % of directions): naive
  // and lab extrapolate (held-out std 7× and 1.8× that of the raw data), mle is determined.
  IMUCAL_REAL_DATA_OR_SKIP(path, "ext-ckexplorer-2023/acc_log.csv");
  head(path, file("half.csv"), 8000);
  tail(path, file("rest.csv"), 8000);
  const auto r = run({"calibrate", file("half.csv").string(), "--validate", file("rest.csv").string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json m = Json::parse(r.out).at("accel").at("methods");
  for (const char* method : {"naive", "lab"}) {
    EXPECT_EQ(m.at(method).at("status"), "ok") << method;
    const double c = m.at(method).at("coverage").get<double>();
    EXPECT_GT(c, 0.2) << method;
    EXPECT_LT(c, 0.5) << method;
    const std::string w = m.at(method).at("warning").get<std::string>();
    EXPECT_NE(w.find("−x"), std::string::npos) << method << ": " << w;
    EXPECT_NE(w.find("coverage"), std::string::npos) << method << ": " << w;
    EXPECT_NE(r.err.find(std::string("warning: accel ") + method + " is weak"), std::string::npos) << r.err;
  }
  // mle: the same coverage reported, no warning (its bias std says the data determine it).
  EXPECT_EQ(m.at("mle").at("warning"), "");
  EXPECT_NEAR(m.at("mle").at("coverage").get<double>(), m.at("lab").at("coverage").get<double>(), 0.05);
  EXPECT_NE(m.at("mle").at("coverage_missing").get<std::string>().find("−x"), std::string::npos);
  // The table: a coverage column and the warning under the row.
  const auto t = run({"calibrate", file("half.csv").string(), "--sensor", "accel", "--method", "lab"});
  EXPECT_NE(t.out.find("cover [%]"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("    (lab: warning, weak fit: coverage "), std::string::npos) << t.out;
}

TEST_F(CliCalibrate, OutOfAWeakFitNeedsForce) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "ext-ckexplorer-2023/acc_log.csv");
  head(path, file("half.csv"), 8000);
  const auto r = run({"calibrate", file("half.csv").string(), "--method", "lab", "--out", file("p.json").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("pass --force"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(file("p.json")));
  const auto f = run({"calibrate", file("half.csv").string(), "--method", "lab", "--force", "--out",
                      file("p.json").string()});
  EXPECT_EQ(f.exit_code, 0) << f.err;
  ASSERT_TRUE(fs::exists(file("p.json")));
  EXPECT_EQ(Json::parse(readFile(file("p.json"))).at("accel").at("method"), "lab");
  // --method all saves mle, which is determined here: no --force needed.
  const auto a = run({"calibrate", file("half.csv").string(), "--out", file("all.json").string()});
  EXPECT_EQ(a.exit_code, 0) << a.err;
  EXPECT_TRUE(fs::exists(file("all.json")));
}

TEST_F(CliCalibrate, LabComputesHhuansMagThatItRefusedWithTheWarning) {
  // hhuan's mag_raw: the geometric fit's bias std is 0.225 of the radius. The lab's function
  // returns a result there; calibrate shows it, weak, instead of refusing.
  IMUCAL_REAL_DATA_OR_SKIP(path, "bno055-hhuan-2025/mag_raw.csv");
  const auto r = run({"calibrate", path.string(), "--columns", "mx,my,mz", "--units", "raw", "--device", "bno055",
                      "--method", "lab", "--json"});
  // The numbers are printed; the job did not determine a calibration: exit 1 unless --force.
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("the lab calibration is weak (exit 1; --force accepts it)"), std::string::npos) << r.err;
  const Json lab = Json::parse(r.out).at("mag").at("methods").at("lab");
  EXPECT_EQ(lab.at("status"), "ok");
  EXPECT_NE(lab.at("warning").get<std::string>().find("bias std 0.22"), std::string::npos) << lab.dump();
  EXPECT_TRUE(lab.at("A").is_array());
  EXPECT_NEAR(lab.at("train").at("mean").get<double>(), 1.0, 0.2);  // field units
  EXPECT_EQ(run({"calibrate", path.string(), "--columns", "mx,my,mz", "--units", "raw", "--device", "bno055",
                 "--method", "lab", "--force"}).exit_code, 0);
}

// --- --split -------------------------------------------------------------------------------------

TEST_F(CliCalibrate, SplitTrainsOnTheFirstFractionAndValidatesOnTheRest) {
  ASSERT_EQ(run({"simulate", "--samples", "1000", "--seed", "5", "--out", file("s.csv").string()}).exit_code, 0);
  // The same halves as two files: the first 500 samples, and the last 500.
  {
    std::ifstream in(file("s.csv"));
    std::ofstream a(file("a.csv")), b(file("b.csv"));
    std::string line;
    int data = 0;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      if (line[0] == 't') {  // the header
        a << line << '\n';
        b << line << '\n';
        continue;
      }
      (data++ < 500 ? a : b) << line << '\n';
    }
  }
  const auto s = run({"calibrate", file("s.csv").string(), "--split", "0.5", "--method", "mle", "--json"});
  ASSERT_EQ(s.exit_code, 0) << s.err;
  EXPECT_NE(s.err.find("samples 1..500 train, 501..1000 validate"), std::string::npos) << s.err;
  const auto v = run({"calibrate", file("a.csv").string(), "--validate", file("b.csv").string(), "--method", "mle", "--json"});
  ASSERT_EQ(v.exit_code, 0) << v.err;
  const Json js = Json::parse(s.out), jv = Json::parse(v.out);
  for (const char* sensor : {"accel", "mag"}) {
    const Json& a = js.at(sensor).at("methods").at("mle");
    const Json& b = jv.at(sensor).at("methods").at("mle");
    EXPECT_EQ(a.at("train").at("n"), 500);
    EXPECT_EQ(a.at("valid").at("n"), 500);
    EXPECT_DOUBLE_EQ(a.at("train").at("std").get<double>(), b.at("train").at("std").get<double>()) << sensor;
    EXPECT_DOUBLE_EQ(a.at("valid").at("std").get<double>(), b.at("valid").at("std").get<double>()) << sensor;
  }
  // Exclusive with --validate; the fraction within (0, 1).
  EXPECT_EQ(run({"calibrate", file("s.csv").string(), "--split", "0.5", "--validate", file("b.csv").string()}).exit_code, 2);
  EXPECT_EQ(run({"calibrate", file("s.csv").string(), "--split", "1"}).exit_code, 2);
  EXPECT_EQ(run({"calibrate", file("s.csv").string(), "--split", "0"}).exit_code, 2);
}

// --- the lab's Part 7 check ----------------------------------------------------------------------

TEST_F(CliCalibrate, Part7CheckIsZeroUpToTheNoiseInTheLabsConvention) {
  // The lab's tumble: noise 5 % of |v| per axis. With N samples on the sphere, the scale of an
  // axis is known to about σ_rel·√(5/N) (each sample informs it by u_x², E[u_x⁴] = 1/5), and the
  // other entries of S − I alike: 6 such σ bound every entry of the aligned check.
  const int n = 2000;
  ASSERT_EQ(run({"simulate", "--samples", std::to_string(n), "--seed", "11", "--out", file("s.csv").string(), "--truth",
                 file("t.json").string()})
                .exit_code,
            0);
  const auto r = run({"calibrate", file("s.csv").string(), "--truth", file("t.json").string(), "--method", "mle", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json doc = Json::parse(r.out);
  const Json truth = Json::parse(readFile(file("t.json")));
  const double bound = 6.0 * 0.05 * std::sqrt(5.0 / n);
  for (const char* sensor : {"accel", "mag"}) {
    const Json& m = doc.at(sensor).at("methods").at("mle");
    const Json& check = m.at("part7_check_aligned");
    const Json& atilde = m.at("Atilde");
    const Json& D = truth.at(sensor).at("D");
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        EXPECT_LT(std::abs(check.at(i).at(j).get<double>()), bound) << sensor << " (" << i << "," << j << ")";
      }
      // Unscaled (Adist = D as the truth file holds it, per sensor unit): for the magnetometer
      // (|v| ≈ 48 µT, radius 1) the diagonal is about 1/48 − 1 ≈ −0.98, far outside the bound.
      double unscaled = -1.0;
      for (int k = 0; k < 3; ++k) unscaled += D.at(i).at(k).get<double>() * atilde.at(k).at(i).get<double>();
      if (std::string(sensor) == "mag") {
        EXPECT_GT(std::abs(unscaled), 0.9) << "unscaled (" << i << "," << i << ")";
      }
    }
    // The unaligned check holds the rotation a tumble cannot see, small for the lab's distortion.
    EXPECT_LT(std::abs(m.at("part7_check").at(0).at(0).get<double>()), 0.05) << sensor;
    // The lab's Atilde (its data divided by |v| first) is Atilde·|v|, so that D·Atilde_lab − I is
    // the check above; for the magnetometer its diagonal is near 1, not 1/48.
    const double v = std::hypot(truth.at(sensor).at("v_world").at(0).get<double>(),
                                truth.at(sensor).at("v_world").at(1).get<double>(),
                                truth.at(sensor).at("v_world").at(2).get<double>());
    EXPECT_NEAR(doc.at(sensor).at("lab_scale").get<double>(), v, 1e-9 * v) << sensor;
    const Json& lab = m.at("Atilde_lab");
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(lab.at(i).at(i).get<double>(), 1.0, 0.25) << sensor << " (" << i << "," << i << ")";
      for (int j = 0; j < 3; ++j) {
        double c = i == j ? -1.0 : 0.0;
        for (int k = 0; k < 3; ++k) c += D.at(i).at(k).get<double>() * lab.at(k).at(j).get<double>();
        EXPECT_NEAR(c, m.at("part7_check").at(i).at(j).get<double>(), 1e-9) << sensor << " (" << i << "," << j << ")";
      }
    }
  }
  // The table: the check under each row, and Atilde/Btilde with --show-matrices.
  const auto t = run({"calibrate", file("s.csv").string(), "--truth", file("t.json").string(), "--method", "mle",
                      "--show-matrices"});
  EXPECT_NE(t.out.find("    Adist*Atilde-I"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("R-aligned"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("    Atilde"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("Btilde"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("    Atilde (lab)"), std::string::npos) << t.out;
  const auto plain = run({"calibrate", file("s.csv").string(), "--method", "mle"});
  EXPECT_EQ(plain.out.find("Atilde"), std::string::npos) << plain.out;
}

// --- --out checked before the work ---------------------------------------------------------------

TEST_F(CliCalibrate, OutInAMissingFolderFailsBeforeTheFit) {
  ASSERT_EQ(run({"simulate", "--samples", "300", "--seed", "2", "--out", file("s.csv").string()}).exit_code, 0);
  const auto r = run({"calibrate", file("s.csv").string(), "--out", "/nonexistent/p.json"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--out: folder /nonexistent does not exist"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("samples;"), std::string::npos) << "loaded the file first: " << r.err;
  EXPECT_EQ(r.out, "");
  // A folder that is a file, and --trace alike.
  const auto t = run({"calibrate", file("s.csv").string(), "--trace", (file("s.csv") / "t.csv").string()});
  EXPECT_EQ(t.exit_code, 2);
  EXPECT_NE(t.err.find("is not a folder"), std::string::npos) << t.err;
  // simulate and record too.
  const auto s = run({"simulate", "--out", "/nonexistent/s.csv"});
  EXPECT_EQ(s.exit_code, 2);
  EXPECT_NE(s.err.find("--out: folder /nonexistent does not exist"), std::string::npos) << s.err;
  const auto rec = run({"record", "--source", "replay:" + file("s.csv").string(), "--out", "/nonexistent/r.csv"});
  EXPECT_EQ(rec.exit_code, 2);
  EXPECT_NE(rec.err.find("--out: folder /nonexistent does not exist"), std::string::npos) << rec.err;
  // apply, fit2d and two-point: refused before the params, the points or the captures are read.
  ASSERT_EQ(run({"calibrate", file("s.csv").string(), "--method", "mle", "--out", file("p.json").string()}).exit_code, 0);
  const auto ap = run({"apply", file("p.json").string(), file("s.csv").string(), "--out", "/nonexistent/c.csv"});
  EXPECT_EQ(ap.exit_code, 2);
  EXPECT_NE(ap.err.find("--out: folder /nonexistent does not exist"), std::string::npos) << ap.err;
  EXPECT_EQ(ap.out, "");
  ASSERT_EQ(run({"simulate", "--case", "ellipse2d", "--samples", "300", "--out", file("e.csv").string()}).exit_code, 0);
  const auto f2 = run({"fit2d", file("e.csv").string(), "--radius", "1", "--out", "/nonexistent/f.json"});
  EXPECT_EQ(f2.exit_code, 2);
  EXPECT_NE(f2.err.find("--out: folder /nonexistent does not exist"), std::string::npos) << f2.err;
  EXPECT_EQ(f2.out, "");
  const auto tp = run({"two-point", file("s.csv").string(), file("s.csv").string(), "--out", "/nonexistent/t.json"});
  EXPECT_EQ(tp.exit_code, 2);
  EXPECT_NE(tp.err.find("--out: folder /nonexistent does not exist"), std::string::npos) << tp.err;
  EXPECT_EQ(tp.out, "");
}

// --- --params: a given calibration as a row -----------------------------------------------------

TEST_F(CliCalibrate, ParamsOfTheSameFitReproduceItsRowExactly) {
  ASSERT_EQ(run({"simulate", "--samples", "1000", "--seed", "7", "--out", file("s.csv").string()}).exit_code, 0);
  ASSERT_EQ(run({"calibrate", file("s.csv").string(), "--split", "0.5", "--method", "lab", "--out",
                 file("p.json").string()}).exit_code, 0);
  const auto r = run({"calibrate", file("s.csv").string(), "--split", "0.5", "--method", "lab", "--params",
                      file("p.json").string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json doc = Json::parse(r.out);
  for (const char* sensor : {"accel", "mag"}) {
    const Json& lab = doc.at(sensor).at("methods").at("lab");
    ASSERT_EQ(doc.at(sensor).at("given").size(), 1U) << sensor;
    const Json& g = doc.at(sensor).at("given").at(0);
    EXPECT_EQ(g.at("label"), "p.json (lab)");
    // The params file holds the fit's numbers (17 digits): the same norms on both halves.
    EXPECT_NEAR(g.at("train").at("std").get<double>(), lab.at("train").at("std").get<double>(), 1e-12) << sensor;
    EXPECT_NEAR(g.at("valid").at("std").get<double>(), lab.at("valid").at("std").get<double>(), 1e-12) << sensor;
    EXPECT_NEAR(g.at("valid").at("mean").get<double>(), lab.at("valid").at("mean").get<double>(), 1e-12) << sensor;
  }
  const auto t = run({"calibrate", file("s.csv").string(), "--method", "mle", "--params", file("p.json").string()});
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("\n  params "), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("    (params: p.json (lab))"), std::string::npos) << t.out;
  // A file that is not a params file: refused, named.
  std::ofstream(file("bad.json")) << "{\"format\": \"nope\"}";
  const auto b = run({"calibrate", file("s.csv").string(), "--params", file("bad.json").string()});
  EXPECT_EQ(b.exit_code, 1);
  EXPECT_NE(b.err.find("--params: "), std::string::npos) << b.err;
  EXPECT_NE(b.err.find("bad.json"), std::string::npos) << b.err;
}

TEST_F(CliCalibrate, ReportDrawsTheValidationSetAndTheGivenCalibration) {
  ASSERT_EQ(run({"simulate", "--samples", "600", "--seed", "8", "--out", file("s.csv").string()}).exit_code, 0);
  ASSERT_EQ(run({"calibrate", file("s.csv").string(), "--method", "lab", "--out", file("p.json").string()}).exit_code, 0);
  const auto r = run({"report", file("s.csv").string(), "--split", "0.5", "--params", file("p.json").string(), "--out",
                      file("rep").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* sensor : {"accel", "mag"}) {
    for (const char* fig : {"valid_norm_", "valid_hist_", "params_norm_", "params_hist_"}) {
      const fs::path png = file("rep") / (std::string(fig) + sensor + ".png");
      EXPECT_TRUE(fs::exists(png)) << png;
    }
    // The validation norm figure's data: 300 validation samples, a column per calibration.
    const std::string csv = readFile(file("rep") / (std::string("valid_norm_") + sensor + ".csv"));
    EXPECT_NE(csv.find("p_json__lab__norm_"), std::string::npos) << csv.substr(0, 300);
    EXPECT_NE(csv.find("mle_norm_"), std::string::npos) << csv.substr(0, 300);
    std::size_t lines = 0;
    for (char c : csv) lines += c == '\n' ? 1 : 0;
    EXPECT_GE(lines, 300U);
    EXPECT_LE(lines, 305U);
  }
  const std::string table = readFile(file("rep") / "table.txt");
  EXPECT_NE(table.find("(params: p.json (lab))"), std::string::npos) << table;
  // Without --split or --validate: no validation figures.
  const auto n = run({"report", file("s.csv").string(), "--out", file("rep2").string()});
  ASSERT_EQ(n.exit_code, 0) << n.err;
  EXPECT_FALSE(fs::exists(file("rep2") / "valid_norm_accel.png"));
}

}  // namespace
