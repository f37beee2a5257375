// imucal report INPUT... --out DIR (issue 7): figures (PNG, SVG, with the CSV data and the gnuplot
// script of each) and one self-contained HTML page for sample logs, online traces and gyro logs.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <set>

#include "commands.hpp"
#include "field_option.hpp"
#include "json_io.hpp"
#include "progress.hpp"
#include "wording.hpp"
#include "html.hpp"
#include "plot.hpp"
#include "input.hpp"
#include "sections.hpp"

namespace imucal::app {

namespace {

namespace fs = std::filesystem;
using report::ReportOptions;

struct ReportArgs {
  std::vector<std::string> inputs;
  std::string out;
  std::string gnuplot = "gnuplot";
  std::string title;
  ReportOptions o;
};

/// A file-name prefix from an input's stem: letters, digits, '-', '_', '.'; others become '_'.
std::string stemPrefix(const std::string& path) {
  std::string s = fs::path(path).stem().string();
  for (char& c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_' || c == '.';
    if (!ok) c = '_';
  }
  if (s.empty()) s = "input";
  return s;
}

std::string nowUtc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return buf;
}

int fail(const std::string& msg) {
  std::cerr << "imucal report: " << msg << '\n';
  return kExitFailed;
}

/// Removes the staging folder when the report does not complete.
struct StagingGuard {
  fs::path dir;
  bool keep = false;
  ~StagingGuard() {
    if (keep || dir.empty()) return;
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

int runReport(const ReportArgs& a) {
  auto gp = report::findGnuplot(a.gnuplot);
  if (!gp) return fail(gp.error());
  const fs::path out = a.out;
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out)) return fail("cannot create the output folder " + a.out + (ec ? ": " + ec.message() : ""));
  // Everything is written into a staging folder first and moved into place only when the whole
  // report succeeded, so a failed run never leaves a half report over a good one.
  StagingGuard staging;
  staging.dir = out / (".imucal-report.partial." + std::to_string(static_cast<long>(::getpid())));
  fs::remove_all(staging.dir, ec);
  if (!fs::create_directory(staging.dir, ec) || ec) {
    return fail("cannot create " + staging.dir.string() + (ec ? ": " + ec.message() : ""));
  }

  std::vector<report::Section> sections;
  std::set<std::string> prefixes;
  for (const std::string& in : a.inputs) {
    std::string prefix;
    if (a.inputs.size() > 1) {
      prefix = stemPrefix(in);
      for (int k = 2; prefixes.count(prefix) != 0; ++k) prefix = stemPrefix(in) + "_" + std::to_string(k);
      prefixes.insert(prefix);
      prefix += "-";
    }
    auto sec = report::buildSection(in, prefix, a.o);
    if (!sec) return fail(sec.error());
    sec.value().flush();
    sections.push_back(std::move(sec).value());
  }

  std::size_t total = 0;
  for (const auto& s : sections) total += s.figures.size();
  Progress progress("rendering figures", total);
  std::size_t done = 0;
  std::string warnings;
  Json manifest;
  manifest["format"] = "imucal.report/1";
  manifest["generated"] = nowUtc();
  manifest["gnuplot"] = gp.value().program;
  manifest["png_terminal"] = gp.value().png_terminal;
  manifest["figures"] = Json::array();
  manifest["files"] = Json::array();
  for (const auto& s : sections) {
    for (const report::Figure& f : s.figures) {
      auto r = report::renderFigure(f, staging.dir, gp.value(), warnings);
      if (!r) return fail(r.error());
      progress.update(++done);
      Json csv = Json::array();
      for (std::size_t k = 0; k < f.tables.size(); ++k) csv.push_back(f.tableFile(k));
      manifest["figures"].push_back({{"name", f.name},
                                     {"title", f.title},
                                     {"section", s.heading},
                                     {"png", f.name + ".png"},
                                     {"svg", f.name + ".svg"},
                                     {"script", f.name + ".gp"},
                                     {"data", csv},
                                     {"width", f.width},
                                     {"height", f.height}});
    }
    for (const auto& [name, content] : s.files) {
      if (auto w = report::writeTextFile(staging.dir / name, content); !w) return fail(w.error());
      manifest["files"].push_back(name);
    }
  }
  progress.finish();
  if (!warnings.empty()) std::cerr << "imucal report: gnuplot said:\n" << warnings;

  // The page.
  report::HtmlBuilder page;
  page.paragraph("Generated " + nowUtc() + " by imucal report with " + gp.value().program + " (" +
                 gp.value().png_terminal + " and svg terminals). Every figure links to its SVG, the "
                 "CSV of its data and the gnuplot script that drew it (run 'gnuplot NAME.gp' in this "
                 "folder to redraw it).");
  page.raw("<ul>\n");
  for (std::size_t i = 0; i < sections.size(); ++i) {
    page.raw("<li><a href=\"#section" + std::to_string(i + 1) + "\">" +
             report::htmlEscape(sections[i].heading) + "</a></li>\n");
  }
  page.raw("</ul>\n");
  for (std::size_t i = 0; i < sections.size(); ++i) {
    const report::Section& s = sections[i];
    page.heading(2, s.heading, "section" + std::to_string(i + 1));
    for (const report::Block& b : s.blocks) {
      if (b.figure < 0) {
        page.raw(b.html);
        continue;
      }
      const report::Figure& f = s.figures[static_cast<std::size_t>(b.figure)];
      report::HtmlFigure hf{f.name, f.title, f.caption, f.width, f.height, {}};
      for (std::size_t k = 0; k < f.tables.size(); ++k) hf.data_files.push_back(f.tableFile(k));
      page.figure(hf);
    }
    if (!s.file_labels.empty()) {
      page.heading(3, "Files");
      page.links(s.file_labels);
    }
  }
  page.links({{"report.json", "the list of figures and files of this report (imucal.report/1)"}});
  const std::string title = a.title.empty() ? "imucal report: " + [&] {
    std::string t;
    for (const std::string& in : a.inputs) t += (t.empty() ? "" : ", ") + fs::path(in).filename().string();
    return t;
  }() : a.title;
  {
    // Both checked after the last byte reached the file (an ofstream's error at its close, in
    // its destructor, went unnoticed: a truncated page on a full disk).
    if (auto w = report::writeTextFile(staging.dir / "report.json", dumpJson(manifest, 2) + "\n"); !w) return fail(w.error());
    if (auto w = report::writeTextFile(staging.dir / "index.html", report::htmlPage(title, page.body())); !w) return fail(w.error());
  }
  // Move into place: everything, then the page last.
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(staging.dir)) files.push_back(e.path());
  std::stable_partition(files.begin(), files.end(), [](const fs::path& p) { return p.filename() != "index.html"; });
  for (const fs::path& p : files) {
    fs::rename(p, out / p.filename(), ec);
    if (ec) return fail("cannot move " + p.string() + " into " + a.out + ": " + ec.message());
  }
  std::cerr << "wrote " << (out / "index.html").string() << " (" << counted(total, "figure") << ", PNG and SVG, with their data and scripts)\n";
  return kExitOk;
}

}  // namespace

Command addReportCommand(CLI::App& root) {
  auto a = std::make_shared<ReportArgs>();
  CLI::App* cmd = root.add_subcommand(
      "report",
      "Figures (PNG and SVG, with the CSV data and gnuplot script of each) and one HTML page for "
      "sample logs (calibration before and after, every method), online traces and gyro logs "
      "(bias, drift, Allan deviation; scale factor with --angle). Needs gnuplot.");
  cmd->add_option("INPUT", a->inputs,
                  "Sample CSV (tumble), online trace (from 'calibrate --method online --trace') or "
                  "gyro log; the kind is told by the columns, or by --kind")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Output folder (created if needed): index.html and the figures")->required();
  cmd->add_option("--kind", a->o.kind,
                  "auto (by the columns: a trace names sensor and state; a log with gyro but no "
                  "accel/mag columns, or a 9-DOF log that never turns, is a gyro log; a file of two "
                  "axes, x,y, or one axis 0 throughout is 2d), samples, trace, gyro or 2d")
      ->check(CLI::IsMember({"auto", "samples", "trace", "gyro", "2d"}))
      ->capture_default_str();
  cmd->add_option("--sensor", a->o.sensor, "samples: accel, mag, or all (those the file has)")
      ->check(CLI::IsMember({"accel", "mag", "all"}))
      ->capture_default_str();
  CLI::Option* validate =
      cmd->add_option("--validate", a->o.validate, "samples: validation file for the table and the validation figures")
          ->check(CLI::ExistingFile);
  cmd->add_option("--split", a->o.split, "samples: train on the first fraction F (0 < F < 1), validate on the rest")
      ->check(finiteRange(1e-9, 1.0 - 1e-9))
      ->excludes(validate);
  cmd->add_option("--params", a->o.params, "samples: a given calibration (imucal.params/1) to draw and tabulate; repeatable")
      ->check(CLI::ExistingFile);
  cmd->add_option("--truth", a->o.truth,
                  "samples: truth of a simulation (imucal.truth/1): errors in the table, truth "
                  "in the online figures, and how often the ±2σ band holds it")
      ->check(CLI::ExistingFile);
  cmd->add_option("--iterations", a->o.lab_iterations, "Iterations of the lab method")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--field", a->o.field_uT,
                  "Magnitude of the local magnetic field with its unit (47.8uT, 47835nT, 0.478G; a bare "
                  "number is uT): the radius of the corrected magnetometer (default 1, field units)")
      ->transform(fieldValueTransform("--field"));
  cmd->add_option("--radius", a->o.radius,
                  "2d: R, the length of the corrected 2D vectors in the points' unit (default 1)")
      ->check(finitePositive());
  cmd->add_option("--rate", a->o.rate_hz, "Sample rate of a log without a time column [Hz] (default 50)")
      ->check(finiteRange(1e-6, 1e7));
  cmd->add_option("--forgetting", a->o.forgetting_s, "online: forgetting time constant [s]; 0 = none")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  cmd->add_option("--duration", a->o.duration_s, "gyro: known length of the log [s] (rate = samples / duration)")
      ->check(finiteRange(1e-6, 1e9));
  cmd->add_option("--skip", a->o.skip_s, "gyro: warm-up skipped at the start [s]")
      ->check(finiteRange(0.0, 1e9))
      ->capture_default_str();
  cmd->add_option("--window", a->o.window_s, "gyro: moving-mean window of the bias over time [s] (default 60 s for logs of 20 min or more, else 1/20 of the log)")
      ->check(finiteRange(1e-9, 1e9));
  cmd->add_option("--reference", a->o.reference_s, "gyro: the drift subtracts the bias of the first REFERENCE s (default min(10, half the log))")
      ->check(finiteRange(1e-9, 1e9));
  cmd->add_option("--angle", a->o.angles_deg,
                  "gyro: a rotation log: the known angle of its rotations [deg] (a comma-separated "
                  "list gives one per rotation); reports the scale factor per rotation")
      ->delimiter(',')
      ->check(finiteRange(1e-6, 1e6));
  cmd->add_option("--min-static", a->o.min_static_s, "gyro, with --angle: shortest static period [s]")
      ->check(finiteRange(0.0, 1e6));
  cmd->add_option("--max-points", a->o.max_points, "Rows of a plotted time series; longer logs plot every k-th sample")
      ->check(CLI::Range(100, 100000000))
      ->capture_default_str();
  cmd->add_option("--gnuplot", a->gnuplot, "The gnuplot program (a name looked up on PATH, or a path)")
      ->capture_default_str();
  cmd->add_option("--title", a->title, "Title of the HTML page");
  addInputOptions(*cmd, a->o.input);
  return {cmd, [a] { return runReport(*a); }};
}

}  // namespace imucal::app
