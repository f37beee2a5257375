// Issue 20, item 9: every CSV imucal writes is a header line of column names and data rows only
// (no `#` line), so that other tools load it without options; what a `#` line used to say is in
// the sidecar FILE.meta.json (imucal.csv-meta/1). Files of the old form (`#` lines first) are
// still read.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_harness.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using imucal::test::readFile;
using imucal::test::writeFile;

std::vector<std::string> splitCommas(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream s(line);
  for (std::string f; std::getline(s, f, ',');) out.push_back(f);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ",") + x;
  return s;
}

struct CsvShape {
  std::vector<std::string> header;
  std::size_t rows = 0;
  bool comment = false;  ///< some line starts with '#'
};

CsvShape shapeOf(const fs::path& p) {
  std::ifstream in(p);
  CsvShape s;
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    if (!line.empty() && line.front() == '#') s.comment = true;
    if (first) {
      s.header = splitCommas(line);
      first = false;
    } else if (!line.empty()) {
      ++s.rows;
    }
  }
  return s;
}

class CliCsv : public imucal::test::CliTest {
 protected:
  CliCsv() { keep_dir_on_failure_ = true; }

  void ok(const std::vector<std::string>& args) {
    const imucal::test::Finished r = run(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }

  /// The file has no `#` line, its header is `columns` and it has `rows` data rows; its sidecar
  /// (when meta) names the same columns, each with a unit.
  void expectCsv(const fs::path& p, const std::vector<std::string>& columns, std::size_t rows, bool meta = true) {
    const CsvShape s = shapeOf(p);
    EXPECT_FALSE(s.comment) << p << " has a '#' line";
    EXPECT_EQ(join(s.header), join(columns)) << p;
    EXPECT_EQ(s.rows, rows) << p;
    if (meta) {
      const fs::path m = p.string() + ".meta.json";
      ASSERT_TRUE(fs::exists(m)) << m;
      const Json j = Json::parse(readFile(m), nullptr, false);
      ASSERT_TRUE(j.is_object()) << m;
      EXPECT_EQ(j.value("format", ""), "imucal.csv-meta/1");
      EXPECT_EQ(j.value("file", ""), p.filename().string());
      EXPECT_FALSE(j.value("written_by", "").empty());
      std::vector<std::string> names;
      for (const Json& c : j.at("columns")) {
        names.push_back(c.at("name").get<std::string>());
        EXPECT_TRUE(c.contains("unit")) << m;
      }
      EXPECT_EQ(join(names), join(columns)) << m;
    }
    spec_ << p.string() << '\t' << join(columns) << '\t' << rows << '\n';
  }

  std::ostringstream spec_;
};

const std::vector<std::string> kLabColumns{"t", "ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz"};
const std::vector<std::string> kGyroColumns{"t", "gx", "gy", "gz", "temp"};

TEST_F(CliCsv, EveryCsvImucalWritesHasOneHeaderLineAndLoadsInOtherTools) {
  const fs::path lab = file("lab.csv");
  ok({"simulate", "--case", "lab", "--samples", "300", "--seed", "2", "--out", lab.string()});
  // The lab's tumble has a gyro only with --path smooth: read the header to know.
  const std::vector<std::string> labcols = shapeOf(lab).header;
  const std::vector<std::string> nine_dof{"t", "ax", "ay", "az", "mx", "my", "mz"};
  ASSERT_TRUE(labcols == kLabColumns || labcols == nine_dof) << join(labcols);
  expectCsv(lab, labcols, 300);
  const fs::path raw = file("raw.csv");
  ok({"simulate", "--case", "lab", "--samples", "50", "--units", "raw", "--out", raw.string()});
  expectCsv(raw, labcols, 50);
  const Json rawmeta = Json::parse(readFile(raw.string() + ".meta.json"));
  EXPECT_EQ(rawmeta["columns"][1]["unit"], "counts");
  const fs::path ell = file("ellipse.csv");
  ok({"simulate", "--case", "ellipse2d", "--samples", "120", "--out", ell.string()});
  expectCsv(ell, {"t", "mx", "my", "mz"}, 120);
  const fs::path still = file("still.csv");
  ok({"simulate", "--case", "stationary", "--duration", "10", "--rate", "50", "--out", still.string()});
  expectCsv(still, kGyroColumns, 500);
  const fs::path rot = file("rot.csv");
  ok({"simulate", "--case", "rotation", "--rate", "50", "--out", rot.string()});
  expectCsv(rot, kGyroColumns, shapeOf(rot).rows);
  EXPECT_GT(shapeOf(rot).rows, 100U);
  const fs::path rec = file("rec.csv");
  ok({"record", "--source", "replay:" + lab.string(), "--out", rec.string()});
  expectCsv(rec, labcols, 300);
  const fs::path trace = file("trace.csv");
  ok({"calibrate", lab.string(), "--method", "online", "--trace", trace.string(), "--trace-every", "10"});
  const CsvShape ts = shapeOf(trace);
  EXPECT_EQ(ts.header.size(), 29U) << join(ts.header);
  EXPECT_GT(ts.rows, 30U);  // accel and mag every 10 of 300 samples
  expectCsv(trace, ts.header, ts.rows);
  const fs::path rep = file("rep");
  ok({"report", lab.string(), "--out", rep.string()});
  std::size_t report_csvs = 0;
  for (const auto& e : fs::directory_iterator(rep)) {
    if (e.path().extension() != ".csv") continue;
    ++report_csvs;
    const CsvShape s = shapeOf(e.path());
    // A figure's data: described in its NAME.gp; the online trace in trace.csv.meta.json.
    expectCsv(e.path(), s.header, s.rows, e.path().filename() == "trace.csv");
    EXPECT_GT(s.rows, 0U) << e.path();
  }
  EXPECT_GE(report_csvs, 8U);
  // What the figure data are is said in their scripts.
  const std::string gp = readFile(rep / "norm_accel.gp");
  EXPECT_NE(gp.find("# norm_accel"), std::string::npos) << gp.substr(0, 600);

  const fs::path specfile = file("spec.tsv");
  writeFile(specfile, spec_.str());
  // The python3 on PATH, or Debian's (/usr/bin/python3, where python3-numpy and python3-pandas
  // install) when only that one has numpy (a pyenv python3 first on PATH has none).
  std::string python;
  for (const char* p : {"python3", "/usr/bin/python3"}) {
    const std::string q = std::string(p) + " -c 'import csv' >/dev/null 2>&1";
    if (std::system(q.c_str()) != 0) continue;
    if (python.empty()) python = p;
    const std::string n = std::string(p) + " -c 'import numpy' >/dev/null 2>&1";
    if (std::system(n.c_str()) == 0) {
      python = p;
      break;
    }
  }
  if (python.empty()) GTEST_SKIP() << "python3 is not installed: the files were checked here, not loaded in Python";
  const std::string cmd = python + " " IMUCAL_SOURCE_DIR "/tests/app/check_csv.py '" + specfile.string() + "' > '" +
                          file("check.out").string() + "' 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string out = readFile(file("check.out"));
  EXPECT_EQ(rc, 0) << out;
  const auto readers = out.find("readers: ");
  ASSERT_NE(readers, std::string::npos) << out;
  std::cout << out.substr(readers);  // which readers ran, and which were not installed
}

TEST_F(CliCsv, OldFilesWithCommentLinesFirstAreStillRead) {
  const fs::path lab = file("lab.csv");
  ok({"simulate", "--case", "lab", "--samples", "400", "--seed", "4", "--out", lab.string()});
  const fs::path old = file("old.csv");
  writeFile(old, "# imucal simulate --case lab --seed 4 --samples 400 --path random; units: t s, accel g, gyro deg/s, mag uT\n" +
                     readFile(lab));
  const imucal::test::Finished a = run({"calibrate", lab.string(), "--method", "mle", "--json"});
  const imucal::test::Finished b = run({"calibrate", old.string(), "--method", "mle", "--json"});
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const Json ja = Json::parse(a.out);
  const Json jb = Json::parse(b.out);
  ASSERT_TRUE(ja.contains("accel") && ja.contains("mag")) << a.out;
  EXPECT_EQ(ja["accel"].dump(), jb["accel"].dump());
  EXPECT_EQ(ja["mag"].dump(), jb["mag"].dump()) << "the '#' line changed what was read";

  // An old trace: a '#' line before and after the header, as calibrate --trace wrote them.
  const fs::path trace = file("trace.csv");
  ok({"calibrate", lab.string(), "--method", "online", "--trace", trace.string(), "--trace-every", "20"});
  std::string text = readFile(trace);
  const std::size_t eol = text.find('\n');
  text = "# imucal online trace: per sensor every K samples\n" + text.substr(0, eol + 1) +
         "# a row with state 'restart' is an estimator restart\n" + text.substr(eol + 1);
  const fs::path oldtrace = file("oldtrace.csv");
  writeFile(oldtrace, text);
  ok({"report", oldtrace.string(), "--out", file("rep").string()});
  EXPECT_TRUE(fs::exists(file("rep") / "online_accel.png"));
}

}  // namespace
