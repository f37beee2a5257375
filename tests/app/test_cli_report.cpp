// End-to-end specifications of `imucal report` (issue 7): a report of a simulated session, of an
// online trace and of a gyro log; every image a valid PNG of the size the manifest states, every
// SVG an SVG document, the page referencing only files that exist; bad input and a missing
// gnuplot give a clear error and a non-zero exit and leave an existing report as it was.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <algorithm>
#include <set>
#include <string>
#include <vector>

#include <csignal>
#include <sys/resource.h>

#include "cli_harness.hpp"
#include "real_data.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using RunResult = imucal::test::Finished;
using imucal::test::readFile;
using imucal::test::writeFile;

struct PngSize {
  bool valid = false;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
};

/// The PNG signature, then the IHDR chunk first (length 13), whose data start with the width and
/// height as big-endian 32-bit integers.
PngSize pngSize(const fs::path& p) {
  const std::string d = readFile(p);
  PngSize s;
  static const unsigned char kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (d.size() < 33 || std::memcmp(d.data(), kSig, 8) != 0) return s;
  auto be32 = [&](std::size_t at) {
    return (static_cast<std::uint32_t>(static_cast<unsigned char>(d[at])) << 24U) |
           (static_cast<std::uint32_t>(static_cast<unsigned char>(d[at + 1])) << 16U) |
           (static_cast<std::uint32_t>(static_cast<unsigned char>(d[at + 2])) << 8U) |
           static_cast<std::uint32_t>(static_cast<unsigned char>(d[at + 3]));
  };
  if (be32(8) != 13 || d.compare(12, 4, "IHDR") != 0) return s;
  s.width = be32(16);
  s.height = be32(20);
  s.valid = s.width > 0 && s.height > 0;
  return s;
}

class CliReport : public imucal::test::CliTest {
 protected:
  CliReport() { keep_dir_on_failure_ = true; }

  /// Checks every figure of a report folder and returns the names of its figures.
  std::set<std::string> checkReport(const fs::path& rep) {
    std::set<std::string> names;
    const Json m = Json::parse(readFile(rep / "report.json"), nullptr, false);
    EXPECT_FALSE(m.is_discarded()) << "report.json is not JSON";
    if (m.is_discarded()) return names;
    EXPECT_EQ(m.value("format", ""), "imucal.report/1");
    const std::string html = readFile(rep / "index.html");
    EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0U);
    for (const Json& f : m.at("figures")) {
      const std::string name = f.at("name");
      names.insert(name);
      const PngSize s = pngSize(rep / f.at("png").get<std::string>());
      EXPECT_TRUE(s.valid) << name << ".png is not a PNG";
      EXPECT_EQ(s.width, f.at("width").get<std::uint32_t>()) << name;
      EXPECT_EQ(s.height, f.at("height").get<std::uint32_t>()) << name;
      std::string svg = readFile(rep / f.at("svg").get<std::string>());
      svg.erase(0, svg.find_first_not_of(" \t\r\n"));
      EXPECT_TRUE(svg.rfind("<?xml", 0) == 0 || svg.rfind("<svg", 0) == 0) << name << ".svg starts with " << svg.substr(0, 20);
      EXPECT_NE(svg.find("</svg>"), std::string::npos) << name << ".svg is not complete";
      EXPECT_TRUE(fs::exists(rep / f.at("script").get<std::string>())) << name;
      for (const Json& c : f.at("data")) {
        const std::string csv = readFile(rep / c.get<std::string>());
        EXPECT_GE(std::count(csv.begin(), csv.end(), '\n'), 2) << c << " has no data rows";
      }
      EXPECT_NE(html.find("src=\"" + f.at("png").get<std::string>() + "\""), std::string::npos)
          << "the page does not show " << name;
    }
    // Every reference of the page is relative and names a file that exists.
    const std::regex ref("(?:href|src)=\"([^\"]*)\"");
    std::size_t refs = 0;
    for (auto it = std::sregex_iterator(html.begin(), html.end(), ref); it != std::sregex_iterator(); ++it) {
      const std::string target = (*it)[1].str();
      if (!target.empty() && target.front() == '#') continue;  // an anchor on the page
      ++refs;
      EXPECT_EQ(target.find("://"), std::string::npos) << target;
      EXPECT_NE(target.front(), '/') << target;
      EXPECT_EQ(target.find(".."), std::string::npos) << target;
      EXPECT_TRUE(fs::exists(rep / target)) << "index.html refers to a missing " << target;
    }
    EXPECT_GT(refs, names.size());
    // No staging folder is left behind.
    for (const auto& e : fs::directory_iterator(rep)) {
      EXPECT_EQ(e.path().filename().string().find(".imucal-report.partial"), std::string::npos);
    }
    return names;
  }
};

TEST_F(CliReport, SimulatedSessionGivesEveryFigureAsValidPngSvgAndAPageOfExistingFiles) {
  const fs::path s = file("session.csv");
  const fs::path t = file("truth.json");
  ASSERT_EQ(run({"simulate", "--case", "lab", "--path", "smooth", "--samples", "3000", "--seed", "7",
                 "--out", s.string(), "--truth", t.string()}).exit_code, 0);
  const fs::path rep = file("rep");
  const RunResult r = run({"report", s.string(), "--truth", t.string(), "--out", rep.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find('\r'), std::string::npos) << "a progress bar on a file";
  const std::set<std::string> names = checkReport(rep);
  for (const char* sensor : {"accel", "mag"}) {
    for (const char* fig : {"norm_", "hist_", "lab_iterations_", "cloud_", "online_"}) {
      EXPECT_EQ(names.count(std::string(fig) + sensor), 1U) << "no figure " << fig << sensor;
    }
  }
  EXPECT_EQ(names.count("online_gyro"), 1U);
  // Sizes as designed: the clouds are 2 x 3 panels at 1200 x 800.
  EXPECT_EQ(pngSize(rep / "cloud_mag.png").width, 1200U);
  EXPECT_EQ(pngSize(rep / "cloud_mag.png").height, 800U);
  // The table is the lab's table of `imucal calibrate` on the same file.
  const RunResult c = run({"calibrate", s.string(), "--truth", t.string()});
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_EQ(readFile(rep / "table.txt"), c.out);
  const std::string html = readFile(rep / "index.html");
  for (const char* m : {">naive<", ">lab<", ">mle<", ">online<"}) EXPECT_NE(html.find(m), std::string::npos) << m;
  // The lab iterations' data: 20 iterations, the step shrinking.
  const std::string lab = readFile(rep / "lab_iterations_mag.csv");
  EXPECT_EQ(std::count(lab.begin(), lab.end(), '\n'), 1 + 20);  // header, 20 rows (no # line)
}

TEST_F(CliReport, AWeakFitIsDrawnWithItsWarningAndTheTableHasTheCoverage) {
  // ckexplorer acc_log's first half never reaches -x: lab is weak (calibrate warns, test_cli_calibrate);
  // the report draws it, says so on stderr, and its HTML table has the coverage and the warning.
  IMUCAL_REAL_DATA_OR_SKIP(path, "ext-ckexplorer-2023/acc_log.csv");
  imucal::test::copyHeadRows(path, file("half.csv"), 8000);
  const fs::path rep = file("rep");
  const RunResult r = run({"report", file("half.csv").string(), "--sensor", "accel", "--out", rep.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: " + file("half.csv").string() + ": accel lab is a weak fit: coverage "),
            std::string::npos) << r.err;
  const std::string html = readFile(rep / "index.html");
  EXPECT_NE(html.find("cover [%]"), std::string::npos);
  EXPECT_NE(html.find("WARNING, weak fit: coverage "), std::string::npos);
  // The coverage in the row is the one calibrate reports (as a percentage, 3 digits).
  const RunResult c = run({"calibrate", file("half.csv").string(), "--sensor", "accel", "--method", "lab", "--json", "--force"});
  ASSERT_EQ(c.exit_code, 0) << c.err;  // --force: a weak fit alone is exit 1 without it
  const double cover = Json::parse(c.out).at("accel").at("methods").at("lab").at("coverage").get<double>();
  char pct[32];
  std::snprintf(pct, sizeof pct, "%.3g", 100.0 * cover);
  EXPECT_NE(html.find(std::string("<td>") + pct + "</td>"), std::string::npos) << pct;
}

TEST_F(CliReport, OnlineTraceOfCalibrateGivesTheOnlineFigures) {
  const fs::path s = file("session.csv");
  ASSERT_EQ(run({"simulate", "--case", "lab", "--path", "smooth", "--samples", "3000", "--seed", "8",
                 "--out", s.string()}).exit_code, 0);
  const fs::path tr = file("trace.csv");
  ASSERT_EQ(run({"calibrate", s.string(), "--method", "online", "--trace", tr.string()}).exit_code, 0);
  const fs::path rep = file("rep");
  const RunResult r = run({"report", tr.string(), "--out", rep.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::set<std::string> names = checkReport(rep);
  EXPECT_EQ(names, (std::set<std::string>{"online_accel", "online_mag", "online_gyro"}));
}

TEST_F(CliReport, StationaryGyroLogGivesBiasDriftAndAllan) {
  const fs::path g = file("still.csv");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "120", "--rate", "100", "--seed", "3",
                 "--out", g.string()}).exit_code, 0);
  const fs::path rep = file("rep");
  const RunResult r = run({"report", g.string(), "--out", rep.string()}, {"IMUCAL_PROGRESS=1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("\rreading "), std::string::npos) << "no progress bar when forced:\n" << r.err;
  const std::set<std::string> names = checkReport(rep);
  EXPECT_EQ(names, (std::set<std::string>{"gyro_bias", "gyro_drift", "gyro_allan"}));
  EXPECT_NE(readFile(rep / "gyro_allan.gp").find("logscale x"), std::string::npos);
}

TEST_F(CliReport, BadInputIsAClearErrorAndKeepsTheExistingReport) {
  const fs::path s = file("good.csv");
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "1000", "--seed", "2", "--out", s.string()}).exit_code, 0);
  const fs::path rep = file("rep");
  ASSERT_EQ(run({"report", s.string(), "--sensor", "accel", "--out", rep.string()}).exit_code, 0);
  const std::string page = readFile(rep / "index.html");
  const std::size_t files = static_cast<std::size_t>(std::distance(fs::directory_iterator(rep), fs::directory_iterator()));

  const fs::path bad = file("bad.csv");
  writeFile(bad, "t,ax,ay,az\n0,1,0,0\n0.02,0,1,zero\n");
  const RunResult r = run({"report", bad.string(), "--out", rep.string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("imucal report:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad.csv:3"), std::string::npos) << "no file and line:\n" << r.err;
  EXPECT_EQ(readFile(rep / "index.html"), page);
  EXPECT_EQ(static_cast<std::size_t>(std::distance(fs::directory_iterator(rep), fs::directory_iterator())), files);

  // A file of neither samples nor a trace, and a trace with a broken row.
  writeFile(bad, "hello world\n");
  EXPECT_EQ(run({"report", bad.string(), "--out", file("rep2").string()}).exit_code, 1);
  EXPECT_FALSE(fs::exists(file("rep2") / "index.html"));
  writeFile(bad, "t,sensor,state,samples,coverage,noise_sigma,bx,by,bz,bx_std,by_std,bz_std\n1,accel,calibrated,5,0.5,0.01,x,0,0,1,1,1\n");
  const RunResult t = run({"report", bad.string(), "--out", file("rep3").string()});
  EXPECT_EQ(t.exit_code, 1);
  EXPECT_NE(t.err.find("bad.csv:2"), std::string::npos) << t.err;
  // An unknown option is a usage error.
  EXPECT_EQ(run({"report", s.string(), "--out", rep.string(), "--no-such-option"}).exit_code, 2);
}

TEST_F(CliReport, MissingGnuplotIsAClearError) {
  const fs::path s = file("good.csv");
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "200", "--seed", "2", "--out", s.string()}).exit_code, 0);
  const RunResult r = run({"report", s.string(), "--out", file("rep").string()}, {"PATH=" + file("empty-bin").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("gnuplot"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not found on PATH"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("apt-get install gnuplot"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(file("rep") / "index.html"));
  const RunResult p = run({"report", s.string(), "--out", file("rep").string(), "--gnuplot", "/no/such/gnuplot"});
  EXPECT_EQ(p.exit_code, 1);
  EXPECT_NE(p.err.find("/no/such/gnuplot"), std::string::npos) << p.err;
}

// Issue 17: a report that failed on a full disk blamed gnuplot, or said "cannot write FILE"
// without why. A write that fails (here: over a file-size limit, RLIMIT_FSIZE, which needs no
// root, with SIGXFSZ ignored so that write() returns EFBIG as on a full disk it returns ENOSPC)
// is named with its file and the system's reason, and no page is left.
TEST_F(CliReport, AFailedWriteNamesTheFileAndTheReason) {
  const fs::path g = file("still.csv");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "120", "--rate", "100", "--seed", "3",
                 "--out", g.string()}).exit_code, 0);
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
  rlimit small = old;
  small.rlim_cur = 16 * 1024;  // [bytes]: below every figure's data table (12 000 samples)
  struct sigaction ignore {};
  struct sigaction old_xfsz {};
  ignore.sa_handler = SIG_IGN;
  ASSERT_EQ(::sigaction(SIGXFSZ, &ignore, &old_xfsz), 0);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  imucal::test::Child c = start({"report", g.string(), "--out", file("rep").string()});  // inherits both
  ::setrlimit(RLIMIT_FSIZE, &old);
  ::sigaction(SIGXFSZ, &old_xfsz, nullptr);
  const RunResult r = imucal::test::waitChild(c);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("imucal report: cannot write " + file("rep").string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(std::string(".csv: ") + std::strerror(EFBIG)), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("gnuplot"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(file("rep") / "index.html"));
}

// --- the look of the figures (issue 20, item 8) ---------------------------------------------

/// The PNG half of a figure's script (the SVG half repeats it), cut into its `plot` commands.
std::vector<std::string> plotCommands(const std::string& gp) {
  const std::string png = gp.substr(0, gp.find(".svg'"));
  std::vector<std::string> out;
  for (std::size_t at = png.find("\nplot "); at != std::string::npos; at = png.find("\nplot ", at + 1)) {
    const std::size_t end = png.find("\nset ", at + 1);
    out.push_back(png.substr(at + 1, end == std::string::npos ? std::string::npos : end - at - 1));
  }
  return out;
}

std::size_t dataRows(const fs::path& csv) {
  const std::string t = readFile(csv);
  const auto lines = static_cast<std::size_t>(std::count(t.begin(), t.end(), '\n'));
  return lines == 0 ? 0 : lines - 1;
}

TEST_F(CliReport, LongLogNormIsAtMost4000FaintPointsOverARunningMedian) {
  const fs::path s = file("long.csv");
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "20000", "--seed", "5", "--out", s.string()}).exit_code, 0);
  const fs::path rep = file("rep");
  const RunResult r = run({"report", s.string(), "--sensor", "accel", "--out", rep.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // 20000 samples: every 5th plotted as points (4000), and 200 windows of 100 samples summarised.
  ASSERT_TRUE(fs::exists(rep / "norm_accel_points.csv"));
  EXPECT_LE(dataRows(rep / "norm_accel_points.csv"), 4000U);
  EXPECT_EQ(dataRows(rep / "norm_accel_band.csv"), 200U);
  const std::string gp = readFile(rep / "norm_accel.gp");
  EXPECT_NE(gp.find("'norm_accel_points.csv' skip 1 using 1:2 with points"), std::string::npos) << gp;
  EXPECT_NE(gp.find("'norm_accel_band.csv' skip 1 using 1:3 with lines"), std::string::npos) << gp;
  EXPECT_NE(gp.find("every 5th sample plotted"), std::string::npos);
  // A short log is still drawn as lines of every sample, in one table.
  const fs::path s2 = file("short.csv");
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "600", "--seed", "5", "--out", s2.string()}).exit_code, 0);
  const fs::path rep2 = file("rep2");
  ASSERT_EQ(run({"report", s2.string(), "--sensor", "accel", "--out", rep2.string()}).exit_code, 0);
  EXPECT_EQ(dataRows(rep2 / "norm_accel.csv"), 600U);
  EXPECT_NE(readFile(rep2 / "norm_accel.gp").find("using 1:2 with lines"), std::string::npos);
}

TEST_F(CliReport, KeysSitOutsideThePlotAreaAndOnlineBandsHaveAPanelPerAxis) {
  const fs::path s = file("session.csv");
  ASSERT_EQ(run({"simulate", "--case", "lab", "--path", "smooth", "--samples", "1500", "--seed", "9",
                 "--out", s.string()}).exit_code, 0);
  const fs::path g = file("still.csv");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "60", "--rate", "50", "--seed", "9",
                 "--out", g.string()}).exit_code, 0);
  const fs::path rep = file("rep");
  const RunResult r = run({"report", s.string(), g.string(), "--out", rep.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::regex inside("set key (inside|(top|bottom|center) (left|right|center))");
  std::size_t scripts = 0;
  for (const auto& e : fs::directory_iterator(rep)) {
    if (e.path().extension() != ".gp") continue;
    ++scripts;
    const std::string gp = readFile(e.path());
    EXPECT_FALSE(std::regex_search(gp, inside)) << e.path().filename() << ": a key inside the plot area";
    for (const std::string& p : plotCommands(gp)) EXPECT_FALSE(p.empty());
  }
  EXPECT_GE(scripts, 12U);
  // The online bias: one panel per axis (one band each), then the coverage.
  for (const char* fig : {"session-online_accel.gp", "session-online_mag.gp"}) {
    const std::vector<std::string> plots = plotCommands(readFile(rep / fig));
    ASSERT_EQ(plots.size(), 4U) << fig;
    for (std::size_t i = 0; i < 3; ++i) {
      const std::string& p = plots[i];
      std::size_t bands = 0;
      for (std::size_t at = p.find("filledcurves"); at != std::string::npos; at = p.find("filledcurves", at + 1)) ++bands;
      EXPECT_EQ(bands, 1U) << fig << " panel " << i << ":\n" << p;
    }
  }
  // The online gyro: bias and scale of each axis in a panel of its own.
  EXPECT_EQ(plotCommands(readFile(rep / "session-online_gyro.gp")).size(), 6U);
}

TEST_F(CliReport, AnAllanPlotOfA10sLogDrawsNoRateRandomWalkLine) {
  const fs::path g = file("ten.csv");
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "10", "--rate", "100", "--seed", "4",
                 "--out", g.string()}).exit_code, 0);
  const fs::path rep = file("rep");
  const RunResult r = run({"report", g.string(), "--out", rep.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string gp = readFile(rep / "gyro_allan.gp");
  EXPECT_EQ(gp.find("slope +1/2"), std::string::npos) << "a +1/2 line on a 10 s log:\n" << gp;
  EXPECT_NE(gp.find("no +1/2 line"), std::string::npos) << "the figure does not say why there is no +1/2 line";
  // The white noise is seen over the 2.5 decades of tau of 10 s at 100 Hz: its -1/2 line stays.
  EXPECT_NE(gp.find("slope -1/2"), std::string::npos);
}

TEST_F(CliReport, FieldUnitsAndAFileWithoutTimeAreSaidInTheLabels) {
  const fs::path s = file("lab.csv");
  ASSERT_EQ(run({"simulate", "--case", "lab", "--samples", "800", "--seed", "6", "--out", s.string()}).exit_code, 0);
  // The same samples without their time column (a free-running log).
  std::ifstream in(s);
  std::ostringstream untimed;
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.front() != '#') untimed << line.substr(line.find(',') + 1) << '\n';
  }
  const fs::path u = file("untimed.csv");
  writeFile(u, untimed.str());
  const fs::path rep = file("rep");
  ASSERT_EQ(run({"report", u.string(), "--sensor", "mag", "--out", rep.string()}).exit_code, 0);
  const std::string gp = readFile(rep / "norm_mag.gp");
  EXPECT_NE(gp.find("set xlabel 'sample index (no time column; --rate HZ for seconds)'"), std::string::npos) << gp;
  EXPECT_EQ(gp.find("/ 50 Hz"), std::string::npos) << "an assumed rate nobody gave";
  EXPECT_NE(gp.find("field units (|B| = 1)"), std::string::npos);
  EXPECT_FALSE(std::regex_search(gp, std::regex("set (x|y)label '[^']*field_units"))) << gp;
  EXPECT_NE(readFile(rep / "norm_mag.csv").find("mle_norm_field_units"), std::string::npos) << "column names keep their unit";
  EXPECT_NE(readFile(rep / "online_mag.gp").find("set xlabel 'sample index"), std::string::npos);
  const fs::path rep2 = file("rep2");
  ASSERT_EQ(run({"report", u.string(), "--sensor", "mag", "--rate", "100", "--out", rep2.string()}).exit_code, 0);
  EXPECT_NE(readFile(rep2 / "norm_mag.gp").find("sample index / 100 Hz (rate assumed from --rate"), std::string::npos);
}

}  // namespace
