#include "sections_validation.hpp"

#include <imucal/estimator/statistics.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "html.hpp"
#include "params_file.hpp"
#include "sections.hpp"
#include "wording.hpp"

namespace imucal::app::report {

namespace {

const char* colourOf(EllipsoidMethod m) {
  switch (m) {
    case EllipsoidMethod::naive: return "#9467bd";
    case EllipsoidMethod::lab: return "#ff7f0e";
    case EllipsoidMethod::mle: return "#1f77b4";
    case EllipsoidMethod::online: return "#2ca02c";
  }
  return "#555555";
}
constexpr const char* kGivenColours[3] = {"#d62728", "#8c564b", "#e377c2"};

std::string columnSafe(std::string s) {
  for (char& c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
    if (!ok) c = '_';
  }
  return s;
}


}  // namespace

std::vector<Figure> correctedNormFigures(const std::string& prefix, const std::string& tag, const std::string& what,
                                         const SensorReport& rep, std::span<const Vec3> m,
                                         const std::vector<DrawnCalibration>& cals, std::size_t max_points) {
  std::vector<Figure> out;
  if (m.size() < 2) return out;
  const std::string sensor = name(rep.sensor);
  const std::string unit = imucal::unit(rep.sensor);
  const std::string runit = rep.radius_unit == "field units" ? "field_units" : rep.radius_unit;
  std::vector<std::vector<double>> corrected(cals.size());
  for (std::size_t k = 0; k < cals.size(); ++k) {
    corrected[k].reserve(m.size());
    for (const Vec3& x : m) corrected[k].push_back(cals[k].cal.correct(x).norm());
  }
  const std::vector<double> raw = norms(m);

  // The norm over the samples.
  {
    Figure f;
    f.name = prefix + tag + "_norm_" + sensor;
    f.title = sensor + ": norm before and after calibration on the " + what;
    f.height = 800;
    f.rows = 2;
    const std::size_t stride = max_points == 0 || m.size() <= max_points ? 1 : (m.size() + max_points - 1) / max_points;
    const std::string note = stride == 1 ? std::string() : " (every " + ordinal(stride) + " sample plotted)";
    Table t;
    std::vector<double> idx, rc;
    std::vector<std::vector<double>> cc(cals.size());
    for (std::size_t i = 0; i < m.size(); i += stride) {
      idx.push_back(static_cast<double>(i + 1));
      rc.push_back(raw[i]);
      for (std::size_t k = 0; k < cals.size(); ++k) cc[k].push_back(corrected[k][i]);
    }
    t.addColumn("sample", idx);
    t.addColumn("raw_norm_" + unit, rc);
    for (std::size_t k = 0; k < cals.size(); ++k) t.addColumn(columnSafe(cals[k].label) + "_norm_" + runit, cc[k]);
    const std::size_t tab = f.addTable(std::move(t), "", sensor + " " + what + ": |m| of the raw samples [" + unit +
                                                           "] and |A (m - b)| of each calibration [" + runit + "]" + note);
    Panel before;
    before.title = "before: |m| of the raw " + what + note;
    before.xlabel = "sample of the " + what;
    before.ylabel = "|m| [" + unit + "]";
    before.curves.push_back({tab, "1:2", "lines lw 1 lc rgb '#555555'", "raw"});
    Panel after;
    after.title = "after: |A (m - b)| of each calibration (radius " + num(rep.radius) + " " + rep.radius_unit + ")";
    after.xlabel = before.xlabel;
    after.ylabel = "|corrected| [" + runit + "]";
    for (std::size_t k = 0; k < cals.size(); ++k) {
      const NormStats s = scalarStats(corrected[k]);
      after.curves.push_back({tab, "1:" + std::to_string(k + 3), "lines lw 1 lc rgb '" + cals[k].colour + "'",
                              cals[k].label + " (std " + num(s.std, 4) + ")"});
    }
    after.functions.push_back({num(rep.radius, 12), "lines dt 2 lw 1.5 lc rgb '#000000'", "radius"});
    f.panels = {before, after};
    f.caption = "The " + what + " of the " + sensor + ": the length of every raw sample (top) and after each "
                "calibration (bottom), none of them fitted on these samples; a calibration that holds keeps the "
                "length at the radius (dashed).";
    out.push_back(std::move(f));
  }

  // The histograms.
  {
    constexpr std::size_t kBins = 60;
    Figure f;
    f.name = prefix + tag + "_hist_" + sensor;
    f.title = sensor + ": histograms of the norms on the " + what + " with fitted normals";
    f.height = 800;
    f.rows = 2;
    const Histogram hr = histogram(raw, kBins);
    Table tr;
    std::vector<double> centre, cr, nr;
    for (std::size_t k = 0; k < kBins; ++k) centre.push_back(hr.lo + (static_cast<double>(k) + 0.5) * hr.binWidth());
    histColumns(raw, hr, cr, nr);
    tr.addColumn("norm_" + unit, centre);
    tr.addColumn("count", cr);
    tr.addColumn("normal", nr);
    const NormStats sr = scalarStats(raw);
    const std::size_t t0 = f.addTable(std::move(tr), "raw", "histogram of |m| of the raw " + what + ": bin centre [" +
                                                                unit + "], count, normal of the same mean and std");
    Panel p0;
    p0.title = "before: |m|, mean " + num(sr.mean, 6) + ", std " + num(sr.std, 4) + " " + unit;
    p0.xlabel = "|m| [" + unit + "]";
    p0.ylabel = "samples per bin";
    p0.set.push_back("set style fill solid 0.35 noborder");
    p0.curves.push_back({t0, "1:2", "boxes lc rgb '#777777'", "raw"});
    p0.curves.push_back({t0, "1:3", "lines lw 2 lc rgb '#000000'", "normal fit"});
    Panel p1;
    p1.title = "after: |A (m - b)| per calibration (the central 99.8 %)";
    p1.xlabel = "|corrected| [" + runit + "]";
    p1.ylabel = "samples per bin";
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const std::vector<double>& v : corrected) {
      std::vector<double> s = v;
      std::sort(s.begin(), s.end());
      lo = std::min(lo, s[s.size() / 1000]);
      hi = std::max(hi, s[s.size() - 1 - s.size() / 1000]);
    }
    if (!cals.empty() && hi > lo) {
      Table tc;
      std::vector<double> cc;
      for (std::size_t k = 0; k < kBins; ++k) cc.push_back(lo + (static_cast<double>(k) + 0.5) * (hi - lo) / kBins);
      tc.addColumn("norm_" + runit, cc);
      for (std::size_t j = 0; j < cals.size(); ++j) {
        std::vector<double> c, n;
        histColumns(corrected[j], histogram(corrected[j], kBins, lo, hi), c, n);
        tc.addColumn(columnSafe(cals[j].label) + "_count", c);
        tc.addColumn(columnSafe(cals[j].label) + "_normal", n);
      }
      const std::size_t t1 = f.addTable(std::move(tc), "corrected",
                                        "histograms of |A (m - b)| per calibration on common bins: bin centre [" +
                                            runit + "], then per calibration the count and the normal");
      for (std::size_t j = 0; j < cals.size(); ++j) {
        const NormStats s = scalarStats(corrected[j]);
        p1.curves.push_back({t1, "1:" + std::to_string(2 + 2 * j), "histeps lw 1.5 lc rgb '" + cals[j].colour + "'",
                             cals[j].label + " (mean " + num(s.mean, 5) + ", std " + num(s.std, 4) + ")"});
        p1.curves.push_back({t1, "1:" + std::to_string(3 + 2 * j), "lines dt 2 lw 1.5 lc rgb '" + cals[j].colour + "'", ""});
      }
    } else {
      p1.set.push_back("set label 'no calibration to draw' at graph 0.5, graph 0.5 center");
      p1.set.push_back("set xrange [0:1]; set yrange [0:1]");
      p1.functions.push_back({"-1", "lines", ""});
    }
    f.panels = {p0, p1};
    f.caption = "Histograms of the norms of the " + what + " before (top) and after (bottom) each calibration, "
                "with the normal of the same mean and std (dashed).";
    out.push_back(std::move(f));
  }
  return out;
}

std::vector<Figure> validationFigures(const std::string& prefix, const SensorReport& rep, std::span<const Vec3> valid,
                                      std::size_t max_points) {
  std::vector<DrawnCalibration> cals;
  for (const MethodResult& m : rep.methods) {
    if (m.fit) cals.push_back({name(m.method), m.fit->cal, colourOf(m.method)});
  }
  for (std::size_t k = 0; k < rep.given.size(); ++k) {
    cals.push_back({"params " + rep.given[k].given.label, rep.given[k].scaled(), kGivenColours[k % 3]});
  }
  return correctedNormFigures(prefix, "valid", "validation data (training calibrations)", rep, valid, cals, max_points);
}

std::vector<Figure> givenFigures(const std::string& prefix, const CalibrationReport& report, const SensorReport& rep,
                                 std::span<const Vec3> train, std::size_t max_points) {
  if (rep.given.empty()) return {};
  std::vector<DrawnCalibration> cals;
  for (std::size_t k = 0; k < rep.given.size(); ++k) {
    cals.push_back({"params " + rep.given[k].given.label, rep.given[k].scaled(), kGivenColours[k % 3]});
  }
  if (const EllipsoidFit* fit = report.chosen(rep.sensor)) {
    cals.push_back({std::string(name(fit->method)) + " (fitted here)", fit->cal, colourOf(fit->method)});
  }
  return correctedNormFigures(prefix, "params", "training data (given calibrations)", rep, train, cals, max_points);
}

std::string validationSetup(const ReportOptions& o, std::span<const Sample>& train,
                            std::optional<std::span<const Sample>>& valid, CalibrateSettings& cs) {
  if (o.split) {
    if (std::string why = splitTrainValid(*o.split, train, valid); !why.empty()) return why;
  }
  if (std::string why = addGivenCalibrations(o.params, cs); !why.empty()) return why;
  return {};
}

void addValidationFigures(Section& sec, const std::string& prefix, const CalibrationReport& report,
                          const SensorReport& rep, std::span<const Sample> train,
                          std::optional<std::span<const Sample>> valid, std::size_t max_points) {
  for (Figure& f : givenFigures(prefix, report, rep, vectorsOf(train, rep.sensor), max_points)) sec.addFigure(std::move(f));
  if (valid) {
    for (Figure& f : validationFigures(prefix, rep, vectorsOf(*valid, rep.sensor), max_points)) sec.addFigure(std::move(f));
  }
}

}  // namespace imucal::app::report
