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
#include <set>
#include <string>
#include <vector>

#include <csignal>
#include <sys/resource.h>

#include "cli_harness.hpp"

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
  EXPECT_EQ(std::count(lab.begin(), lab.end(), '\n'), 1 + 1 + 20);  // comment, header, 20 rows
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

}  // namespace
