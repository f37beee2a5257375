#include "sections.hpp"
#include "sections_2d.hpp"
#include "plane2d.hpp"
#include "gyro_scale_figure.hpp"

#include "online_trace.hpp"

#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/gyro_characterisation.hpp>
#include <imucal/estimator/static_segments.hpp>
#include <imucal/estimator/statistics.hpp>
#include <imucal/estimator/units.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <iostream>
#include <sstream>

#include "calibrate.hpp"
#include "gyro_timing.hpp"
#include "json_io.hpp"
#include "sections_validation.hpp"
#include "trace_file.hpp"
#include "wording.hpp"

namespace imucal::app::report {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kAxis[3] = {"x", "y", "z"};
constexpr const char* kAxisColour[3] = {"#d62728", "#2ca02c", "#1f77b4"};

const char* methodColour(const std::string& m) {
  if (m == "naive") return "#9467bd";
  if (m == "lab") return "#ff7f0e";
  if (m == "mle") return "#1f77b4";
  if (m == "online") return "#2ca02c";
  return "#555555";
}

std::string lc(const char* colour) { return std::string("lc rgb '") + colour + "'"; }

std::string col(std::size_t c) { return "$" + std::to_string(c); }

/// Every k-th index so that at most max rows remain.
std::size_t strideFor(std::size_t n, std::size_t max) {
  return max == 0 || n <= max ? 1 : (n + max - 1) / max;
}

std::string strideNote(std::size_t stride) {
  return stride == 1 ? std::string() : " (every " + ordinal(stride) + " sample plotted)";
}

/// Time axis of a log: the file's stamps from the first one; without a time column the sample
/// index, or with --rate the index / rate in s (said as assumed in the label).
struct TimeAxis {
  std::vector<double> t_s;
  std::string label;
  /// x of a trace row = its t [s] times this: the online pipeline stamps a log without a time
  /// column at index / rate (rate_hz, 50 Hz by default), so without --rate x is the index again.
  double trace_scale = 1.0;
};

TimeAxis timeAxis(std::span<const Sample> samples, std::optional<double> rate_hz, double pipeline_rate_hz) {
  TimeAxis a;
  a.t_s.resize(samples.size());
  const bool timed = !samples.empty() && samples.front().has(Channel::time);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    a.t_s[i] = timed ? static_cast<double>(samples[i].t_ns - samples.front().t_ns) * 1e-9
               : rate_hz ? static_cast<double>(i) / *rate_hz
                         : static_cast<double>(i);
  }
  if (timed) {
    a.label = "t [s] (from the file's time column)";
  } else if (rate_hz) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "t [s] = sample index / %g Hz (rate assumed from --rate: no time column)", *rate_hz);
    a.label = buf;
  } else {
    a.label = "sample index (no time column; --rate HZ for seconds)";
    a.trace_scale = pipeline_rate_hz;
  }
  return a;
}

/// The name of the time column of a figure's table: "t_s", or "sample_index" when the axis is
/// the sample index (a log without a time column and no --rate; see timeAxis).
std::string timeColumn(const std::string& tlabel) {
  return tlabel.rfind("sample index", 0) == 0 ? "sample_index" : "t_s";
}

// --- calibration tables ------------------------------------------------------------------------

HtmlTable labTable(const SensorReport& s) {
  HtmlTable t;
  t.caption = std::string(name(s.sensor)) + ": norm mean and std (N-1) of the raw vectors [" +
              unit(s.sensor) + "] and of the corrected vectors [" + (s.radius_unit == "field units" ? std::string("field units, |B| = 1") : s.radius_unit) + "]";
  t.header = {"method", "train mean", "train std", "valid mean", "valid std", "cover [%]"};
  const bool truth = !s.methods.empty() && s.methods.front().bias_error.has_value();
  if (truth) {
    t.header.push_back(std::string("|db| [") + unit(s.sensor) + "]");
    t.header.push_back("|dA| (rel)");
  }
  t.header.push_back("note");
  auto row = [&](const std::string& label, const NormStats* tr, const std::optional<NormStats>& va,
                 std::optional<double> coverage, std::optional<double> db, std::optional<double> dA,
                 const std::string& note) {
    std::vector<std::string> r{label, tr ? num(tr->mean) : "-", tr ? num(tr->std) : "-",
                               va ? num(va->mean) : "-", va ? num(va->std) : "-",
                               coverage ? num(100.0 * *coverage, 3) : "-"};
    if (truth) {
      r.push_back(db ? num(*db) : "-");
      r.push_back(dA ? num(*dA) : "-");
    }
    r.push_back(note);
    t.rows.push_back(std::move(r));
  };
  row("raw", &s.raw_train, s.raw_valid, std::nullopt, std::nullopt, std::nullopt, "");
  for (const MethodResult& m : s.methods) {
    if (!m.fit) {
      row(name(m.method), nullptr, std::nullopt, m.coverage, std::nullopt, std::nullopt, "failed: " + m.error);
      continue;
    }
    // The same words as calibrate's table: the weak-fit warning first, then any note.
    std::string note = "residual rms " + num(m.fit->residual_rms, 4);
    if (!m.warning.empty()) note = "WARNING, weak fit: " + m.warning + "; " + note;
    if (!m.note.empty()) note += "; " + m.note;
    row(name(m.method), &m.train, m.valid, m.coverage, m.bias_error, m.matrix_error, note);
  }
  for (const GivenResult& g : s.given) {
    row("params", &g.train, g.valid, g.coverage, g.bias_error, g.matrix_error, g.given.label);
  }
  return t;
}

// --- figures of a tumble ----------------------------------------------------------------------

struct SensorData {
  Sensor sensor = Sensor::accel;
  std::vector<Vec3> m;
  std::vector<double> t_s;
  std::string unit;
  std::string radius_unit;   ///< in column names: "g", "uT" or "field_units"
  std::string radius_label;  ///< in axis labels: "g", "uT" or "field units (|B| = 1)"
  double radius = 1.0;
};

/// A log longer than this is drawn as faint points over a running median and 5-95 % band (a line
/// through every noisy sample of a long log is a solid blob); a shorter one as lines.
constexpr std::size_t kLongLog = 1000;
/// Windows of the running median of a long log.
constexpr std::size_t kBandWindows = 200;

Figure normFigure(const std::string& prefix, const SensorData& d, const SensorReport& rep,
                  const std::string& tlabel, std::size_t max_points) {
  Figure f;
  f.name = prefix + "norm_" + name(d.sensor);
  f.title = std::string(name(d.sensor)) + ": norm before and after calibration over time";
  f.height = 800;
  f.rows = 2;
  const bool long_log = d.m.size() > kLongLog;
  const std::size_t stride =
      thinningStride(d.m.size(), long_log ? std::min(max_points == 0 ? kMaxScatterPoints : max_points, kMaxScatterPoints)
                                          : max_points);
  std::vector<const MethodResult*> ok;
  for (const MethodResult& m : rep.methods) {
    if (m.fit) ok.push_back(&m);
  }
  // Every sample's norms (the band is computed from all of them), then every stride-th plotted.
  std::vector<std::vector<double>> all(ok.size() + 1);
  for (const Vec3& v : d.m) {
    all[0].push_back(v.norm());
    for (std::size_t k = 0; k < ok.size(); ++k) all[k + 1].push_back(ok[k]->fit->cal.correct(v).norm());
  }
  std::vector<std::string> names{std::string("raw_norm_") + d.unit};
  for (const MethodResult* m : ok) names.push_back(std::string(name(m->method)) + "_norm_" + d.radius_unit);
  Table t;
  std::vector<double> tc;
  for (std::size_t i = 0; i < d.m.size(); i += stride) tc.push_back(d.t_s[i]);
  t.addColumn(timeColumn(tlabel), tc);
  for (std::size_t k = 0; k < all.size(); ++k) {
    std::vector<double> c;
    for (std::size_t i = 0; i < d.m.size(); i += stride) c.push_back(all[k][i]);
    t.addColumn(names[k], c);
  }
  const std::string what = std::string(name(d.sensor)) + ": |m| of the raw samples [" + d.unit +
                           "] and |A (m - b)| of each calibration [" + d.radius_label + "], " +
                           (timeColumn(tlabel) == "t_s" ? "t [s]" : "sample index");
  const std::size_t tab = f.addTable(std::move(t), "points", what + strideNote(stride));
  std::size_t band_tab = 0;
  if (long_log) {
    Table b;
    bool first = true;
    for (std::size_t k = 0; k < all.size(); ++k) {
      const Band band = runningBand(d.t_s, all[k], kBandWindows);
      if (first) b.addColumn(timeColumn(tlabel), band.t);
      first = false;
      b.addColumn(names[k] + "_p05", band.lo);
      b.addColumn(names[k] + "_median", band.median);
      b.addColumn(names[k] + "_p95", band.hi);
    }
    band_tab = f.addTable(std::move(b), "band",
                          what + ": per window of " + std::to_string(d.m.size() / kBandWindows) +
                              " samples, the mean time and the 5 %, 50 % and 95 % quantiles of each norm");
  }
  const std::string points = long_log ? "points pt 7 ps 0.25 " : "lines lw 1 ";
  const double fade = long_log ? 0.75 : 0.0;
  Panel raw;
  raw.title = "before: |m| of the raw samples" + strideNote(stride) +
              (long_log ? "; line: running median, band: 5-95 %" : "");
  raw.xlabel = tlabel;
  raw.ylabel = "|m| [" + d.unit + "]";
  raw.set.push_back("set autoscale xfix");  // the time axis ends with the data
  if (long_log) {
    raw.curves.push_back({band_tab, "1:2:4", "filledcurves fs transparent solid 0.25 noborder lc rgb '#555555'", "5-95 %"});
  }
  raw.curves.push_back({tab, "1:2", points + faintColour("#555555", fade), long_log ? "" : "raw"});
  if (long_log) raw.curves.push_back({band_tab, "1:3", "lines lw 2 lc rgb '#000000'", "raw (median)"});
  Panel after;
  after.title = "after: |A (m - b)| of each method (radius " + num(d.radius) + " " + d.radius_label + ")" +
                (long_log ? "; lines: running medians" : "");
  after.xlabel = tlabel;
  after.ylabel = "|corrected| [" + d.radius_label + "]";
  after.set.push_back("set autoscale xfix");
  for (std::size_t k = 0; k < ok.size(); ++k) {
    const std::string mname = name(ok[k]->method);
    const std::string title = mname + " (std " + num(ok[k]->train.std, 4) + ")";
    after.curves.push_back({tab, "1:" + std::to_string(k + 3), points + faintColour(methodColour(mname), fade),
                            long_log ? "" : title});
  }
  if (long_log) {
    for (std::size_t k = 0; k < ok.size(); ++k) {
      const std::string mname = name(ok[k]->method);
      after.curves.push_back({band_tab, "1:" + std::to_string(3 + 3 * (k + 1)), "lines lw 2 " + lc(methodColour(mname)),
                              mname + " (std " + num(ok[k]->train.std, 4) + ")"});
    }
  }
  after.functions.push_back({num(d.radius, 12), "lines dt 2 lw 1.5 lc rgb '#000000'", "radius"});
  f.panels = {raw, after};
  f.caption = "Top: the length of every raw " + std::string(name(d.sensor)) +
              " sample over time. Bottom: the length after each method's calibration; a good "
              "calibration keeps it at the radius (dashed) whatever the orientation." +
              (long_log ? " A long log: the samples are faint points (at most " + std::to_string(kMaxScatterPoints) +
                              "), the lines are running medians over " + std::to_string(kBandWindows) +
                              " windows of all samples, the grey band holds 90 % of the raw norms."
                        : std::string());
  return f;
}

}  // namespace

void histColumns(std::span<const double> x, const Histogram& h, std::vector<double>& count,
                 std::vector<double>& normal) {
  const NormStats s = scalarStats(x);
  const double w = h.binWidth();
  for (std::size_t k = 0; k < h.counts.size(); ++k) {
    const double c = h.lo + (static_cast<double>(k) + 0.5) * w;
    count.push_back(static_cast<double>(h.counts[k]));
    double pdf = 0.0;
    if (s.std > 0.0) {
      const double z = (c - s.mean) / s.std;
      pdf = std::exp(-0.5 * z * z) / (s.std * std::sqrt(2.0 * std::numbers::pi));
    }
    normal.push_back(static_cast<double>(x.size()) * w * pdf);
  }
}

namespace {

Figure histFigure(const std::string& prefix, const SensorData& d, const SensorReport& rep) {
  Figure f;
  f.name = prefix + "hist_" + name(d.sensor);
  f.title = std::string(name(d.sensor)) + ": histograms of the norms with fitted normals";
  f.height = 800;
  f.rows = 2;
  constexpr std::size_t kBins = 60;
  const std::vector<double> raw = norms(d.m);
  const Histogram hr = histogram(raw, kBins);
  Table tr;
  std::vector<double> centre;
  for (std::size_t k = 0; k < kBins; ++k) centre.push_back(hr.lo + (static_cast<double>(k) + 0.5) * hr.binWidth());
  std::vector<double> cr;
  std::vector<double> nr;
  histColumns(raw, hr, cr, nr);
  tr.addColumn(std::string("norm_") + d.unit, centre);
  tr.addColumn("count", cr);
  tr.addColumn("normal", nr);
  const NormStats sr = scalarStats(raw);
  const std::size_t t0 = f.addTable(std::move(tr), "raw",
                                    "histogram of |m| of the raw samples: bin centre [" + d.unit +
                                        "], count, and the normal of the same mean and std as "
                                        "expected counts per bin");
  Panel p0;
  p0.title = "before: |m|, mean " + num(sr.mean, 6) + ", std " + num(sr.std, 4) + " " + d.unit;
  p0.xlabel = "|m| [" + d.unit + "]";
  p0.ylabel = "samples per bin";
  p0.set.push_back("set style fill solid 0.35 noborder");
  p0.curves.push_back({t0, "1:2", "boxes lc rgb '#777777'", "raw"});
  p0.curves.push_back({t0, "1:3", "lines lw 2 lc rgb '#000000'", "normal fit"});

  // The corrected norms of every method on common bins.
  std::vector<const MethodResult*> ok;
  std::vector<std::vector<double>> cn;
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (const MethodResult& m : rep.methods) {
    if (!m.fit) continue;
    ok.push_back(&m);
    std::vector<double> v;
    v.reserve(d.m.size());
    for (const Vec3& x : d.m) v.push_back(m.fit->cal.correct(x).norm());
    // Range: the central 99.8 % of every method, so a few wild samples do not squash the plot.
    std::vector<double> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    lo = std::min(lo, sorted[sorted.size() / 1000]);
    hi = std::max(hi, sorted[sorted.size() - 1 - sorted.size() / 1000]);
    cn.push_back(std::move(v));
  }
  Panel p1;
  p1.title = "after: |A (m - b)| per method (the central 99.8 %)";
  p1.xlabel = "|corrected| [" + d.radius_label + "]";
  p1.ylabel = "samples per bin";
  if (!ok.empty() && hi > lo) {
    Table tc;
    std::vector<double> cc;
    for (std::size_t k = 0; k < kBins; ++k) cc.push_back(lo + (static_cast<double>(k) + 0.5) * (hi - lo) / kBins);
    tc.addColumn(std::string("norm_") + d.radius_unit, cc);
    for (std::size_t j = 0; j < ok.size(); ++j) {
      const Histogram h = histogram(cn[j], kBins, lo, hi);
      std::vector<double> c;
      std::vector<double> n;
      histColumns(cn[j], h, c, n);
      tc.addColumn(std::string(name(ok[j]->method)) + "_count", c);
      tc.addColumn(std::string(name(ok[j]->method)) + "_normal", n);
    }
    const std::size_t t1 = f.addTable(std::move(tc), "corrected",
                                      "histograms of |A (m - b)| per method on common bins: bin "
                                      "centre [" + d.radius_unit + "], then per method the count "
                                      "and the normal of the same mean and std");
    for (std::size_t j = 0; j < ok.size(); ++j) {
      const std::string mname = name(ok[j]->method);
      p1.curves.push_back({t1, "1:" + std::to_string(2 + 2 * j), "histeps lw 1.5 " + lc(methodColour(mname)),
                           mname + " (mean " + num(ok[j]->train.mean, 5) + ", std " + num(ok[j]->train.std, 4) + ")"});
      p1.curves.push_back({t1, "1:" + std::to_string(3 + 2 * j), "lines dt 2 lw 1.5 " + lc(methodColour(mname)), ""});
    }
  } else {
    p1.set.push_back("set label 'no calibration succeeded' at graph 0.5, graph 0.5 center");
    p1.set.push_back("set xrange [0:1]; set yrange [0:1]");
    p1.functions.push_back({"-1", "lines", ""});
  }
  f.panels = {p0, p1};
  f.caption = "Histograms of the sample norms before (top) and after (bottom) calibration, each "
              "with the normal distribution of the same mean and standard deviation (dashed for "
              "the methods). A calibration narrows the spread around the radius.";
  return f;
}

std::optional<Figure> labIterationsFigure(const std::string& prefix, const SensorData& d, int iterations,
                                          std::string& note) {
  EllipsoidFitOptions o;
  o.radius = d.radius;
  o.lab_iterations = iterations;
  o.keep_history = true;
  auto fit = fitEllipsoid(d.m, EllipsoidMethod::lab, o);
  if (!fit) {
    note = "lab method failed: " + fit.error().message;
    return std::nullopt;
  }
  const auto& hist = fit.value().history;
  Figure f;
  f.name = prefix + "lab_iterations_" + name(d.sensor);
  f.title = std::string(name(d.sensor)) + ": the lab method's parameters over its iterations";
  f.width = 1200;
  f.height = 800;
  f.rows = 2;
  f.cols = 2;
  Table t;
  std::vector<double> it;
  std::array<std::vector<double>, 9> a;
  std::array<std::vector<double>, 3> b;
  std::vector<double> step;
  std::vector<double> nmean;
  std::vector<double> nstd;
  for (std::size_t k = 0; k < hist.size(); ++k) {
    const auto& [A, B] = hist[k];
    it.push_back(static_cast<double>(k + 1));
    for (int i = 0; i < 9; ++i) a[static_cast<std::size_t>(i)].push_back(A(i / 3, i % 3));
    for (int i = 0; i < 3; ++i) b[static_cast<std::size_t>(i)].push_back(B(i));
    if (k == 0) {
      step.push_back(kNaN);
    } else {
      const auto& [A0, B0] = hist[k - 1];
      step.push_back(std::sqrt((A - A0).squaredNorm() + (B - B0).squaredNorm()));
    }
    // The corrected norm in the lab's unit form Atilde m + Btilde.
    double s1 = 0.0;
    double s2 = 0.0;
    for (const Vec3& x : d.m) {
      const double r = (A * x + B).norm();
      s1 += r;
      s2 += r * r;
    }
    const double n = static_cast<double>(d.m.size());
    nmean.push_back(s1 / n);
    nstd.push_back(std::sqrt(std::max(0.0, (s2 - s1 * s1 / n) / (n - 1.0))));
  }
  t.addColumn("iteration", it);
  for (int i = 0; i < 9; ++i) t.addColumn("Atilde" + std::to_string(i / 3) + std::to_string(i % 3), a[static_cast<std::size_t>(i)]);
  for (int i = 0; i < 3; ++i) t.addColumn("Btilde" + std::to_string(i), b[static_cast<std::size_t>(i)]);
  t.addColumn("step", step);
  t.addColumn("norm_mean", nmean);
  t.addColumn("norm_std", nstd);
  const std::size_t tab = f.addTable(std::move(t), "",
                                     "lab method (Dorveaux et al. 2009), after each iteration: Atilde "
                                     "(row-major) [1/" + d.unit + "], Btilde [1], the step "
                                     "||dAtilde, dBtilde||, and the mean and std of |Atilde m + Btilde| (unit sphere)");
  Panel pa;
  pa.title = "Atilde entries (diagonal thick) [1/" + d.unit + "]";
  pa.xlabel = "iteration";
  pa.ylabel = "Atilde_ij";
  pa.set.push_back("set key outside right");
  for (int i = 0; i < 9; ++i) {
    const bool diag = i / 3 == i % 3;
    pa.curves.push_back({tab, "1:" + std::to_string(2 + i),
                         std::string("linespoints pt 7 ps 0.5 ") + (diag ? "lw 2.5 " : "lw 1 dt 2 ") + lc(kAxisColour[i / 3]),
                         "A" + std::to_string(i / 3) + std::to_string(i % 3)});
  }
  Panel pb;
  pb.title = "Btilde [1]";
  pb.xlabel = "iteration";
  pb.ylabel = "Btilde_i";
  pb.set.push_back("set key outside right");
  for (int i = 0; i < 3; ++i) {
    pb.curves.push_back({tab, "1:" + std::to_string(11 + i), "linespoints pt 7 ps 0.5 lw 2 " + lc(kAxisColour[i]),
                         std::string("B") + kAxis[i]});
  }
  Panel ps;
  ps.title = "step size per iteration (log scale)";
  ps.xlabel = "iteration";
  ps.ylabel = "||change of (Atilde, Btilde)||";
  ps.logy = true;
  ps.curves.push_back({tab, "1:14", "linespoints pt 7 ps 0.6 lw 1.5 lc rgb '#000000'", "step"});
  Panel pn;
  pn.title = "std of |Atilde m + Btilde| (unit sphere)";
  pn.xlabel = "iteration";
  pn.ylabel = "norm std [1]";
  pn.curves.push_back({tab, "1:16", "linespoints pt 7 ps 0.6 lw 1.5 " + lc(methodColour("lab")), "std"});
  f.panels = {pa, pb, ps, pn};
  f.caption = "The lab's iterative least squares, from A = I, B = -mean: each iteration maps the "
              "corrected samples onto their projections on the unit sphere and composes the "
              "correction. The parameters settle within a few iterations; the step shrinks "
              "geometrically.";
  note.clear();
  return f;
}

/// The trace rows of one sensor: its estimates (restarts: false) or its restart rows (true).
std::vector<const TraceRow*> rowsOf(const std::vector<TraceRow>& rows, const std::string& sensor,
                                    bool restarts = false) {
  std::vector<const TraceRow*> r;
  for (const TraceRow& x : rows) {
    if (x.sensor == sensor && x.isRestart() == restarts) r.push_back(&x);
  }
  return r;
}

/// Each restart as a dotted vertical line across a panel; with label, its cause at the top and one
/// key entry for them all.
void markRestarts(Panel& p, const std::vector<const TraceRow*>& restarts, bool label) {
  if (restarts.empty()) return;
  for (const TraceRow* r : restarts) {
    p.set.push_back("set arrow from " + num(r->t_s, 12) + ", graph 0 to " + num(r->t_s, 12) +
                    ", graph 1 nohead dt 3 lw 1.5 lc rgb '#d62728' front");
    if (label) {
      p.set.push_back("set label " + gpQuote(r->cause) + " at " + num(r->t_s, 12) +
                      ", graph 0.98 rotate by 90 right offset -0.6,0 font ',8' tc rgb '#d62728' front");
    }
  }
  if (!label) return;
  p.functions.push_back({"1/0", "lines dt 3 lw 1.5 lc rgb '#d62728'",
                         "restart (" + std::to_string(restarts.size()) + "; cause at the top)"});
}

double stateLevel(const std::string& s) {
  if (s == "calibrated" || s == "estimating") return 2.0;
  if (s == "converging") return 1.0;
  return 0.0;
}

struct OnlineSummary {
  std::array<double, 3> inside2{kNaN, kNaN, kNaN};  ///< fraction of calibrated rows with |b - b_true| <= 2σ
  std::size_t judged = 0;
};

/// Online estimate of an ellipsoid sensor: bias ± 2σ over time, and coverage and state.
Figure onlineFigure(const std::string& prefix, const std::string& sensor, const std::string& u,
                    const std::vector<const TraceRow*>& rows, const std::vector<const TraceRow*>& restarts,
                    const std::optional<Vec3>& truth, const std::string& tlabel, OnlineSummary& summary) {
  Figure f;
  f.name = prefix + "online_" + sensor;
  f.title = sensor + ": online estimate over time with its ±2σ band and the coverage";
  Table t;
  std::vector<double> tt;
  std::array<std::vector<double>, 3> b;
  std::array<std::vector<double>, 3> s;
  std::vector<double> cov;
  std::vector<double> state;
  std::vector<double> n;
  std::array<double, 3> lo_axis;
  lo_axis.fill(std::numeric_limits<double>::infinity());
  std::array<double, 3> hi_axis;
  hi_axis.fill(-std::numeric_limits<double>::infinity());
  std::array<std::size_t, 3> inside{};
  for (const TraceRow* r : rows) {
    tt.push_back(r->t_s);
    const bool shown = r->state != "collecting";
    for (int i = 0; i < 3; ++i) {
      b[static_cast<std::size_t>(i)].push_back(shown ? r->b[static_cast<std::size_t>(i)] : kNaN);
      s[static_cast<std::size_t>(i)].push_back(shown ? r->b_std[static_cast<std::size_t>(i)] : kNaN);
    }
    cov.push_back(100.0 * r->coverage);
    state.push_back(stateLevel(r->state));
    n.push_back(r->samples);
    if (r->state == "calibrated") {
      for (std::size_t i = 0; i < 3; ++i) {
        lo_axis[i] = std::min(lo_axis[i], r->b[i] - 2.0 * r->b_std[i]);
        hi_axis[i] = std::max(hi_axis[i], r->b[i] + 2.0 * r->b_std[i]);
        if (truth && std::abs(r->b[i] - (*truth)(static_cast<int>(i))) <= 2.0 * r->b_std[i]) ++inside[i];
      }
      if (truth) ++summary.judged;
    }
  }
  if (!std::isfinite(lo_axis[0]) && !rows.empty()) {
    // Never calibrated: the range of the second half of the converging estimate.
    const double t_mid = 0.5 * (rows.front()->t_s + rows.back()->t_s);
    for (const TraceRow* r : rows) {
      if (r->state == "collecting" || r->t_s < t_mid) continue;
      for (std::size_t i = 0; i < 3; ++i) {
        lo_axis[i] = std::min(lo_axis[i], r->b[i] - 2.0 * r->b_std[i]);
        hi_axis[i] = std::max(hi_axis[i], r->b[i] + 2.0 * r->b_std[i]);
      }
    }
  }
  if (truth && summary.judged > 0) {
    for (std::size_t i = 0; i < 3; ++i) summary.inside2[i] = static_cast<double>(inside[i]) / static_cast<double>(summary.judged);
  }
  t.addColumn(timeColumn(tlabel), tt);
  for (int i = 0; i < 3; ++i) t.addColumn(std::string("b") + kAxis[i] + "_" + u, b[static_cast<std::size_t>(i)]);
  for (int i = 0; i < 3; ++i) t.addColumn(std::string("b") + kAxis[i] + "_std_" + u, s[static_cast<std::size_t>(i)]);
  t.addColumn("coverage_percent", cov);
  t.addColumn("state", state);
  t.addColumn("samples_applied", n);
  const std::size_t tab = f.addTable(std::move(t), "",
                                     sensor + " online estimate over time: " + (timeColumn(tlabel) == "t_s" ? "t [s]" : "sample index") + ", bias b [" + u +
                                         "] and its 1-sigma std (empty while collecting), sphere "
                                         "coverage [%], state (0 collecting, 1 converging, 2 "
                                         "calibrated), samples applied");
  // One panel per axis (three overlapping bands would merge into one grey block), each scaled to
  // its own axis's calibrated estimate and truth, then the coverage.
  f.rows = 4;
  f.height = 1150;
  for (int i = 0; i < 3; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    Panel pb;
    pb.title = std::string("b") + kAxis[i] + " with its ±2σ band" + (truth ? " (dashed: truth)" : "");
    pb.xlabel = tlabel;
    pb.ylabel = std::string("b") + kAxis[i] + " [" + u + "]";
    pb.set.push_back(kKeyOutsideRight);
    pb.set.push_back("set autoscale xfix");
    if (std::isfinite(lo_axis[ui]) && hi_axis[ui] > lo_axis[ui]) {
      double l = lo_axis[ui];
      double h = hi_axis[ui];
      if (truth) {
        l = std::min(l, (*truth)(i));
        h = std::max(h, (*truth)(i));
      }
      const double pad = 0.15 * (h - l);
      pb.set.push_back("set yrange [" + num(l - pad, 10) + ":" + num(h + pad, 10) + "]");
    }
    const std::size_t bc = 2 + ui;
    const std::size_t sc = 5 + ui;
    pb.curves.push_back({tab, "1:(" + col(bc) + "-2*" + col(sc) + "):(" + col(bc) + "+2*" + col(sc) + ")",
                         "filledcurves fs transparent solid 0.25 noborder " + lc(kAxisColour[i]), "±2σ"});
    pb.curves.push_back({tab, "1:" + std::to_string(bc), "lines lw 1.5 " + lc(kAxisColour[i]), std::string("b") + kAxis[i]});
    if (truth) pb.functions.push_back({num((*truth)(i), 12), "lines dt 2 lw 1.5 " + lc(kAxisColour[i]), "truth"});
    markRestarts(pb, restarts, i == 0);
    f.panels.push_back(pb);
  }
  Panel pc;
  pc.title = "coverage of the sphere of directions, and the estimator's state";
  pc.xlabel = tlabel;
  pc.ylabel = "coverage [%]";
  pc.set.push_back("set autoscale xfix");
  pc.set.push_back("set yrange [0:105]");
  pc.set.push_back("set y2range [-0.2:2.2]");
  pc.set.push_back("set y2tics ('collecting' 0, 'converging' 1, 'calibrated' 2)");  // key below: y2 labels on the right
  pc.curves.push_back({tab, "1:8", "lines lw 2 lc rgb '#000000'", "coverage"});
  pc.curves.push_back({tab, "1:9", "steps lw 1.5 lc rgb '#ff7f0e' axes x1y2", "state (right axis)"});
  markRestarts(pc, restarts, false);
  f.panels.push_back(pc);
  f.width = 1000;
  alignPanels(f, 0.08, 0.74);  // room on the right for the key of the restarts
  f.caption = "The online estimator's bias estimate as it runs through the log, with a band of "
              "two of its own standard deviations; below, the fraction of the sphere of corrected "
              "directions seen so far, and when the estimate was accepted (calibrated)." +
              (restarts.empty() ? std::string()
                                : " Dotted red lines: the estimator restarted there (" +
                                      std::to_string(restarts.size()) + "; the cause at the top).");
  return f;
}

Figure onlineGyroFigure(const std::string& prefix, const std::vector<const TraceRow*>& rows,
                        const std::string& tlabel) {
  Figure f;
  f.name = prefix + "online_gyro";
  f.title = "gyro: online bias and scale over time with their ±2σ bands";
  Table t;
  std::vector<double> tt;
  std::array<std::vector<double>, 12> c;
  for (const TraceRow* r : rows) {
    tt.push_back(r->t_s);
    for (std::size_t i = 0; i < 3; ++i) {
      c[i].push_back(r->b[i]);
      c[3 + i].push_back(r->b_std[i]);
      c[6 + i].push_back(r->s[i]);
      c[9 + i].push_back(r->s_std[i]);
    }
  }
  t.addColumn(timeColumn(tlabel), tt);
  const char* names[4] = {"b%s_dps", "b%s_std_dps", "s%s", "s%s_std"};
  for (std::size_t g = 0; g < 4; ++g) {
    for (std::size_t i = 0; i < 3; ++i) {
      char buf[32];
      std::snprintf(buf, sizeof buf, names[g], kAxis[i]);
      t.addColumn(buf, c[g * 3 + i]);
    }
  }
  const std::size_t tab = f.addTable(std::move(t), "",
                                     "online gyro filter over time: " + (timeColumn(tlabel) == "t_s" ? std::string("t [s]") : "sample index") +
                                         ", bias [deg/s], its std, "
                                     "scale factor [1] (true rate = (reading - bias) / scale), its std");
  // One panel per axis and quantity (bias left, scale right), each scaled to the estimate once the
  // filter settled: the first 10 % of its run (the start-up transient, where σ is large) would
  // otherwise set the scale and hide the drift.
  double t_first = kNaN;
  for (const TraceRow* r : rows) {
    if (r->state == "estimating") {
      t_first = r->t_s;
      break;
    }
  }
  const double t_settled = std::isfinite(t_first) && !rows.empty()
                               ? t_first + 0.1 * (rows.back()->t_s - t_first)
                               : -std::numeric_limits<double>::infinity();
  const auto settledRange = [&](std::size_t value, std::size_t sd) -> std::string {
    double l = std::numeric_limits<double>::infinity();
    double h = -l;
    for (std::size_t k = 0; k < rows.size(); ++k) {
      if (rows[k]->state != "estimating" || rows[k]->t_s < t_settled) continue;
      const double v = c[value][k];
      const double w = std::isfinite(c[sd][k]) ? 2.0 * c[sd][k] : 0.0;
      if (!std::isfinite(v)) continue;
      l = std::min(l, v - w);
      h = std::max(h, v + w);
    }
    if (!std::isfinite(l) || !(h > l)) return {};
    const double pad = 0.15 * (h - l);
    return "set yrange [" + num(l - pad, 10) + ":" + num(h + pad, 10) + "]";
  };
  f.rows = 3;
  f.cols = 2;
  f.width = 1200;
  f.height = 1000;
  for (int i = 0; i < 3; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const std::size_t bc = 2 + ui;
    const std::size_t sc = 8 + ui;
    Panel pb;
    pb.title = std::string("bias ") + kAxis[i] + " with ±2σ (scaled to the settled estimate)";
    pb.xlabel = tlabel;
    pb.ylabel = std::string("b") + kAxis[i] + " [deg/s]";
    if (std::string r = settledRange(ui, 3 + ui); !r.empty()) pb.set.push_back(r);
    pb.curves.push_back({tab, "1:(" + col(bc) + "-2*" + col(bc + 3) + "):(" + col(bc) + "+2*" + col(bc + 3) + ")",
                         "filledcurves fs transparent solid 0.25 noborder " + lc(kAxisColour[i]), "±2σ"});
    pb.curves.push_back({tab, "1:" + std::to_string(bc), "lines lw 1.5 " + lc(kAxisColour[i]), std::string("b") + kAxis[i]});
    Panel ps;
    ps.title = std::string("scale ") + kAxis[i] + " with ±2σ";
    ps.xlabel = tlabel;
    ps.ylabel = std::string("s") + kAxis[i] + " [1]";
    if (std::string r = settledRange(6 + ui, 9 + ui); !r.empty()) ps.set.push_back(r);
    ps.curves.push_back({tab, "1:(" + col(sc) + "-2*" + col(sc + 3) + "):(" + col(sc) + "+2*" + col(sc + 3) + ")",
                         "filledcurves fs transparent solid 0.25 noborder " + lc(kAxisColour[i]), "±2σ"});
    ps.curves.push_back({tab, "1:" + std::to_string(sc), "lines lw 1.5 " + lc(kAxisColour[i]), std::string("s") + kAxis[i]});
    f.panels.push_back(pb);
    f.panels.push_back(ps);
  }
  f.caption = "The online gyro filter (attitude, bias, per-axis scale), started once the "
              "accelerometer (and magnetometer) calibrations were accepted.";
  return f;
}

Figure cloudFigure(const std::string& prefix, const SensorData& d, const EllipsoidFit& fit) {
  Figure f;
  f.name = prefix + "cloud_" + name(d.sensor);
  f.title = std::string(name(d.sensor)) + ": point clouds before and after calibration (" +
            name(fit.method) + "), three projections, unit circle";
  f.width = 1200;
  f.height = 800;
  f.rows = 2;
  f.cols = 3;
  constexpr std::size_t kMaxPoints = 4000;
  const std::size_t stride = strideFor(d.m.size(), kMaxPoints);
  const double rs = fit.cal.sensorRadius();
  std::array<std::vector<double>, 3> before;
  std::array<std::vector<double>, 3> after;
  for (std::size_t i = 0; i < d.m.size(); i += stride) {
    const Vec3 a = fit.cal.correct(d.m[i]) / fit.cal.radius;
    for (std::size_t j = 0; j < 3; ++j) {
      before[j].push_back(d.m[i](static_cast<int>(j)) / rs);
      after[j].push_back(a(static_cast<int>(j)));
    }
  }
  Table tb;
  Table ta;
  for (std::size_t j = 0; j < 3; ++j) {
    tb.addColumn(kAxis[j], before[j]);
    ta.addColumn(kAxis[j], after[j]);
  }
  const std::size_t ib = f.addTable(std::move(tb), "before",
                                    "raw samples divided by the fitted ellipsoid's size " + num(rs) +
                                        " " + d.unit + " (so the unit circle compares)" + strideNote(stride));
  const std::size_t ia = f.addTable(std::move(ta), "after",
                                    "corrected samples A (m - b) / radius, " + std::string(name(fit.method)) +
                                        strideNote(stride));
  const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (int stage = 0; stage < 2; ++stage) {
    for (const auto& pr : pairs) {
      Panel p;
      p.title = std::string(stage == 0 ? "before" : "after") + ": " + kAxis[pr[0]] + kAxis[pr[1]];
      p.xlabel = std::string(kAxis[pr[0]]) + (stage == 0 ? " / " + num(rs, 4) + " " + d.unit : " [radius]");
      p.ylabel = std::string(kAxis[pr[1]]) + (stage == 0 ? " / " + num(rs, 4) + " " + d.unit : " [radius]");
      p.equal_axes = true;
      p.parametric = true;
      p.set.push_back("unset key");
      p.curves.push_back({stage == 0 ? ib : ia, std::to_string(pr[0] + 1) + ":" + std::to_string(pr[1] + 1),
                          std::string("points pt 7 ps 0.25 lc rgb '") + (stage == 0 ? "#80555555" : "#801f77b4") + "'", ""});
      p.functions.push_back({"cos(t), sin(t)", "lines lw 1.5 lc rgb '#d62728'", "unit circle"});
      f.panels.push_back(std::move(p));
    }
  }
  f.caption = "Top: the raw samples (scaled by the fitted ellipsoid's size) seen along z, y and "
              "x; the offset from the red unit circle is the bias, the elongation the scale "
              "errors. Bottom: after calibration the points lie on the unit sphere." +
              strideNote(stride);
  return f;
}

HtmlTable onlineTable(const std::vector<TraceRow>& rows, const std::map<std::string, Vec3>& truth,
                      const std::map<std::string, OnlineSummary>& summaries) {
  HtmlTable t;
  t.caption = "online estimate at the end of the log (bias in the sensor's unit, gyro in deg/s)";
  t.header = {"sensor", "state", "samples", "coverage", "bx ± σ", "by ± σ", "bz ± σ", "truth", "in ±2σ (x, y, z)"};
  for (const char* s : {"accel", "mag", "gyro"}) {
    const TraceRow* last = nullptr;
    for (const TraceRow& r : rows) {
      if (r.sensor == s && !r.isRestart()) last = &r;
    }
    if (last == nullptr) continue;
    std::vector<std::string> row{s, last->state, num(last->samples), std::isfinite(last->coverage) ? num(100.0 * last->coverage, 3) + " %" : "-"};
    for (std::size_t i = 0; i < 3; ++i) row.push_back(num(last->b[i], 6) + " ± " + num(last->b_std[i], 3));
    const auto tr = truth.find(s);
    row.push_back(tr == truth.end() ? "-" : num(tr->second(0), 5) + ", " + num(tr->second(1), 5) + ", " + num(tr->second(2), 5));
    const auto su = summaries.find(s);
    if (su != summaries.end() && su->second.judged > 0) {
      row.push_back(num(100 * su->second.inside2[0], 3) + ", " + num(100 * su->second.inside2[1], 3) + ", " +
                    num(100 * su->second.inside2[2], 3) + " % of " + std::to_string(su->second.judged) + " rows");
    } else {
      row.push_back("-");
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

/// The online figures and table of a trace (from a file or from running the pipeline here).
void addOnline(Section& sec, const std::string& prefix, const std::vector<TraceRow>& rows,
               const std::map<std::string, std::string>& units, const std::map<std::string, Vec3>& truth,
               const std::string& tlabel) {
  std::map<std::string, OnlineSummary> summaries;
  std::vector<Figure> figs;
  for (const char* s : {"accel", "mag"}) {
    const auto r = rowsOf(rows, s);
    if (r.empty()) continue;
    const auto tr = truth.find(s);
    std::optional<Vec3> tv;
    if (tr != truth.end()) tv = tr->second;
    OnlineSummary sum;
    const auto u = units.find(s);
    figs.push_back(onlineFigure(prefix, s, u == units.end() ? "" : u->second, r, rowsOf(rows, s, true), tv,
                                tlabel, sum));
    summaries[s] = sum;
  }
  const auto g = rowsOf(rows, "gyro");
  if (!g.empty()) figs.push_back(onlineGyroFigure(prefix, g, tlabel));
  sec.html().table(onlineTable(rows, truth, summaries));
  for (Figure& f : figs) sec.addFigure(std::move(f));
}

// --- samples --------------------------------------------------------------------------------

Result<Section, std::string> samplesSection(const std::string& path, const hw::SampleLog& log,
                                            const std::string& prefix, const ReportOptions& o) {
  Section sec;
  sec.kind = "samples";
  sec.heading = path + " (samples)";
  std::vector<Sensor> sensors;
  for (Sensor s : {Sensor::accel, Sensor::mag}) {
    const bool want = o.sensor == "all" || o.sensor == name(s);
    const bool has = (log.channels & static_cast<std::uint8_t>(channelOf(s))) != 0;
    if (want && has) sensors.push_back(s);
    if (want && !has && o.sensor != "all") {
      return Unexpected{path + " has no " + name(s) + " columns (" + (s == Sensor::accel ? "ax,ay,az" : "mx,my,mz") + ")"};
    }
  }
  if (sensors.empty()) {
    return Unexpected{path + " has neither accelerometer (ax,ay,az) nor magnetometer (mx,my,mz) columns"};
  }
  std::optional<hw::SampleLog> valid;
  if (!o.validate.empty()) {
    auto v = loadSamples(o.validate, o.input);
    if (!v) return Unexpected{v.error()};
    valid = std::move(v).value();
  }
  std::optional<SensorTruthFile> truth;
  if (!o.truth.empty()) {
    auto t = readTruth(o.truth);
    if (!t) return Unexpected{t.error()};
    truth = t.value();
  }
  const double rate = o.rate_hz.value_or(50.0);
  CalibrateSettings cs;
  cs.sensors = sensors;
  cs.lab_iterations = o.lab_iterations;
  cs.field_uT = o.field_uT;
  cs.rate_hz = rate;
  cs.forgetting_time_s = o.forgetting_s;
  std::ostringstream trace;
  cs.trace = &trace;
  cs.trace_every = std::max<std::size_t>(1, log.samples.size() / 800);
  std::span<const Sample> tspan(log.samples);
  std::optional<std::span<const Sample>> vspan;
  if (valid) vspan = std::span<const Sample>(valid->samples);
  if (auto e = validationSetup(o, tspan, vspan, cs); !e.empty()) return Unexpected{e};  // sections_validation.cpp
  const CalibrationReport rep = runCalibration(tspan, vspan, truth ? &*truth : nullptr, cs);
  // A weak fit is drawn (the lab's numbers on every file) but said on stderr as calibrate says it.
  for (const SensorReport& s : rep.sensors) {
    for (const MethodResult& m : s.methods) {
      if (m.fit && !m.warning.empty()) {
        std::cerr << "imucal report: warning: " << path << ": " << name(s.sensor) << " " << name(m.method)
                  << " is a weak fit: " << m.warning << '\n';
      }
    }
  }

  std::ostringstream table;
  printTable(table, rep);
  sec.addFile(prefix + "table.txt", table.str(), "the lab's table as 'imucal calibrate' prints it");
  sec.addFile(prefix + "calibration.json", dumpJson(reportJson(rep), 2) + "\n",
              "every method's result (A, b, Atilde, Btilde, norms) as 'imucal calibrate --json' prints it");
  sec.addFile(prefix + "trace.csv", trace.str(),
              "the online trace ('imucal calibrate --method online --trace'), every " +
                  std::to_string(cs.trace_every) + " samples");
  sec.addFile(prefix + "trace.csv.meta.json",
              csvMetaFile(prefix + "trace.csv", "imucal report (the online pipeline's trace)", traceColumns(), kTraceNotes)
                  .text,
              "trace.csv's columns and units (imucal.csv-meta/1)");
  sec.html().paragraph(path + ": " + std::to_string(log.samples.size()) + " samples; " +
                       log.drops.summary() + (valid ? "; validation: " + o.validate + ", " +
                                                          std::to_string(valid->samples.size()) + " samples"
                                                    : std::string()) +
                       (truth ? "; truth: " + o.truth : std::string()) + ".");
  sec.html().heading(3, "Norm mean and std per method (the lab's table)");
  for (const SensorReport& s : rep.sensors) sec.html().table(labTable(s));
  if (rep.gyro) {
    const GyroEstimate& g = rep.gyro->estimate;
    HtmlTable gt;
    gt.caption = "gyro, online filter (true rate = (reading - bias) / scale)";
    gt.header = {"axis", "bias [deg/s]", "bias std", "scale", "scale std"};
    for (int i = 0; i < 3; ++i) {
      gt.rows.push_back({kAxis[i], num(g.bias_dps(i)), num(g.bias_std_dps(i), 3), num(g.scale(i)), num(g.scale_std(i), 3)});
    }
    sec.html().table(gt);
  }

  const TimeAxis ta = timeAxis(log.samples, o.rate_hz, rate);
  std::map<std::string, std::string> units{{"accel", "g"}, {"mag", "uT"}, {"gyro", "deg/s"}};
  std::map<std::string, Vec3> truth_b;
  for (const SensorReport& sr : rep.sensors) {
    SensorData d;
    d.sensor = sr.sensor;
    d.unit = unit(sr.sensor);
    d.radius = sr.radius;
    d.radius_unit = sr.radius_unit == "field units" ? "field_units" : sr.radius_unit;
    d.radius_label = sr.radius_unit == "field units" ? "field units (|B| = 1)" : sr.radius_unit;
    for (std::size_t i = 0; i < tspan.size(); ++i) {  // the training samples (all without --split)
      if (!log.samples[i].has(channelOf(sr.sensor))) continue;
      d.m.push_back(log.samples[i].vec(sr.sensor));
      d.t_s.push_back(ta.t_s[i]);
    }
    if (truth) {
      const auto& t = sr.sensor == Sensor::accel ? truth->accel : truth->mag;
      if (t) truth_b[name(sr.sensor)] = t->b;
    }
    sec.html().heading(3, std::string(name(sr.sensor)) + " (" + std::to_string(d.m.size()) + " samples)");
    sec.addFigure(normFigure(prefix, d, sr, ta.label, o.max_points));
    sec.addFigure(histFigure(prefix, d, sr));
    std::string note;
    if (auto f = labIterationsFigure(prefix, d, o.lab_iterations, note)) {
      sec.addFigure(std::move(*f));
    } else {
      sec.html().paragraph(note);
    }
    addValidationFigures(sec, prefix, rep, sr, tspan, vspan, o.max_points);  // sections_validation.cpp
    if (const EllipsoidFit* fit = rep.chosen(sr.sensor)) {
      sec.addFigure(cloudFigure(prefix, d, *fit));
    } else {
      sec.html().paragraph("no calibration of the " + std::string(name(sr.sensor)) + " succeeded: no point clouds");
    }
  }
  std::istringstream tin(trace.str());
  auto rows = readTrace(tin, "online trace");
  sec.html().heading(3, "Online estimators");
  if (rows) {
    if (ta.trace_scale != 1.0) {
      for (TraceRow& r : rows.value()) r.t_s *= ta.trace_scale;
    }
    addOnline(sec, prefix, rows.value(), units, truth_b, ta.label);
  } else {
    sec.html().paragraph("no online trace: " + rows.error());
  }
  return sec;
}

// --- trace ----------------------------------------------------------------------------------

Result<Section, std::string> traceSection(const std::string& path, const std::string& prefix) {
  auto rows = readTraceFile(path);
  if (!rows) return Unexpected{rows.error()};
  Section sec;
  sec.kind = "trace";
  sec.heading = path + " (online trace)";
  sec.html().paragraph(path + ": " + std::to_string(rows.value().size()) +
                       " rows of an online trace ('imucal calibrate --method online --trace').");
  const std::map<std::string, std::string> units{{"accel", "g"}, {"mag", "uT"}, {"gyro", "deg/s"}};
  addOnline(sec, prefix, rows.value(), units, {}, "t [s]");
  return sec;
}

// --- gyro -----------------------------------------------------------------------------------

struct GyroLog {
  std::vector<Vec3> rate_dps;
  std::vector<double> t_s;
  double dt_s = 0.0;
  std::array<bool, 3> axes{true, true, true};
  std::string rate_source;
};

/// The gyro samples of a log, their sample interval and times, found as `imucal gyro` finds
/// them (gyroTiming).
Result<GyroLog, std::string> gyroLog(const std::string& path, const hw::SampleLog& l,
                                     const std::array<bool, 3>& axes, const ReportOptions& o) {
  GyroLog g;
  g.axes = axes;
  if ((l.channels & static_cast<std::uint8_t>(Channel::gyro)) == 0) {
    return Unexpected{path + ": no gyro columns (name them with --columns gx,gy,gz)"};
  }
  for (const Sample& s : l.samples) g.rate_dps.push_back(s.gyro_dps);
  const std::size_t n = g.rate_dps.size();
  if (n < 8) return Unexpected{path + ": fewer than 8 gyro samples"};
  auto timing = gyroTiming(path, l, o.rate_hz, o.duration_s);
  if (!timing) return Unexpected{timing.error()};
  g.dt_s = timing.value().dt_s;
  g.t_s = std::move(timing.value().t_s);
  g.rate_source = std::move(timing.value().rate_source);
  return g;
}

/// The time axis of a gyro figure: seconds, and where they come from unless the file's stamps.
std::string gyroTimeLabel(const GyroLog& g) {
  if (g.rate_source.rfind("the file's time stamps", 0) == 0) return "t [s] (from the file's time column)";
  return "t [s] = sample index / " + num(1.0 / g.dt_s, 6) + " Hz (" + g.rate_source + ")";
}

std::string axisCell(const std::array<bool, 3>& axes, std::size_t i, const std::optional<double>& v, int prec = 6) {
  return axes[i] && v ? num(*v, prec) : "-";
}

Figure gyroRateFigure(const std::string& prefix, const GyroLog& g, const GyroDrift* drift,
                      std::size_t max_points) {
  Figure f;
  f.name = prefix + "gyro_bias";
  f.title = "gyro: rate and bias (moving mean) over time";
  f.height = drift ? 800 : 500;
  f.rows = drift ? 2 : 1;
  // A long log as faint points (at most kMaxScatterPoints), so that the moving mean below, not
  // a solid blob of noise, carries the eye; a short one as lines.
  const bool long_log = g.rate_dps.size() > kLongLog;
  const std::size_t stride =
      thinningStride(g.rate_dps.size(), long_log ? std::min(max_points == 0 ? kMaxScatterPoints : max_points,
                                                            kMaxScatterPoints)
                                                 : max_points);
  Table tr;
  std::vector<double> t;
  std::array<std::vector<double>, 3> r;
  for (std::size_t k = 0; k < g.rate_dps.size(); k += stride) {
    t.push_back(g.t_s[k]);
    for (std::size_t i = 0; i < 3; ++i) r[i].push_back(g.axes[i] ? g.rate_dps[k](static_cast<int>(i)) : kNaN);
  }
  tr.addColumn("t_s", t);
  for (std::size_t i = 0; i < 3; ++i) tr.addColumn(std::string("g") + kAxis[i] + "_dps", r[i]);
  const std::size_t t0 = f.addTable(std::move(tr), "rate", "gyro rate as read: t [s], gx, gy, gz [deg/s]" + strideNote(stride));
  Panel p0;
  p0.title = "rate as read" + strideNote(stride);
  p0.xlabel = gyroTimeLabel(g);
  p0.ylabel = "rate [deg/s]";
  p0.set.push_back("set autoscale xfix");
  for (std::size_t i = 0; i < 3; ++i) {
    if (g.axes[i]) {
      p0.curves.push_back({t0, "1:" + std::to_string(i + 2),
                           long_log ? "points pt 7 ps 0.25 " + faintColour(kAxisColour[i], 0.6) : "lines lw 1 " + lc(kAxisColour[i]),
                           long_log ? "" : std::string("g") + kAxis[i]});
      // The key of faint points: a point of full size and colour (no data).
      if (long_log) p0.functions.push_back({"1/0", "points pt 7 ps 1 " + lc(kAxisColour[i]), std::string("g") + kAxis[i]});
    }
  }
  f.panels.push_back(p0);
  if (drift) {
    Table tb;
    tb.addColumn("t_s", drift->t_s);
    for (std::size_t i = 0; i < 3; ++i) {
      std::vector<double> v = drift->bias_dps[i];
      if (!g.axes[i]) std::fill(v.begin(), v.end(), kNaN);
      tb.addColumn(std::string("bias_") + kAxis[i] + "_dps", v);
    }
    const std::size_t t1 = f.addTable(std::move(tb), "moving_mean", "gyro bias over time: centre of each moving-mean window t [s], mean rate per axis [deg/s]");
    // The change of each axis's bias since the first window: the axes' biases differ by far
    // more than they drift (-2.9 and +1.3 deg/s against 0.05), so on one absolute scale the
    // drift is a flat line; the starting value of each is in the key.
    Panel p1;
    p1.title = "bias drift: moving mean of the rate minus its first window";
    p1.xlabel = gyroTimeLabel(g);
    p1.ylabel = "bias - first window [deg/s]";
    p1.set.push_back("set autoscale xfix");
    for (std::size_t i = 0; i < 3; ++i) {
      if (!g.axes[i] || drift->bias_dps[i].empty()) continue;
      const double b0 = drift->bias_dps[i].front();
      p1.curves.push_back({t1, "1:($" + std::to_string(i + 2) + "-(" + num(b0, 12) + "))",
                           "linespoints pt 7 ps 0.4 lw 1.5 " + lc(kAxisColour[i]),
                           std::string("bias ") + kAxis[i] + " (from " + num(b0, 5) + " deg/s)"});
    }
    p1.functions.push_back({"0", "lines dt 2 lc rgb '#000000'", ""});
    f.panels.push_back(p1);
  }
  f.caption = "The stationary gyro log as read (top) and how its bias changed over time, the moving "
              "mean of the rate minus its first window (bottom; the absolute values are in the CSV "
              "and the key): a bias that wanders is what the drift and the Allan deviation "
              "quantify.";
  return f;
}

Figure gyroDriftFigure(const std::string& prefix, const GyroLog& g, const GyroDrift& d, double reference_s) {
  Figure f;
  f.name = prefix + "gyro_drift";
  f.title = "gyro: integrated drift (angle after subtracting the bias of the first " + num(reference_s, 3) + " s)";
  Table t;
  t.addColumn("t_s", d.t_s);
  for (std::size_t i = 0; i < 3; ++i) {
    std::vector<double> v = d.angle_deg[i];
    if (!g.axes[i]) std::fill(v.begin(), v.end(), kNaN);
    t.addColumn(std::string("angle_") + kAxis[i] + "_deg", v);
  }
  const std::size_t tab = f.addTable(std::move(t), "", "integral of (rate - reference bias) dt at the moving-mean times: t [s], angle per axis [deg]");
  Panel p;
  p.xlabel = gyroTimeLabel(g);
  p.ylabel = "integrated angle [deg]";
  for (std::size_t i = 0; i < 3; ++i) {
    if (!g.axes[i]) continue;
    p.curves.push_back({tab, "1:" + std::to_string(i + 2), "lines lw 2 " + lc(kAxisColour[i]),
                        std::string(kAxis[i]) + ": " + num(d.drift_deg_per_h(static_cast<int>(i)), 4) + " deg/h"});
  }
  p.functions.push_back({"0", "lines dt 2 lc rgb '#000000'", ""});
  f.panels = {p};
  f.caption = "The angle a strapdown integration of this still gyro would accumulate with the "
              "bias of the first seconds removed; its slope is the drift (deg/h, in the key).";
  return f;
}

/// The decades of cluster time a slope line of the Allan plot needs (see allanFigure): the -1/2
/// line the whole log's, the +1/2 line those past the bias-instability minimum.
constexpr double kSlopeDecades = 1.0;
constexpr double kRiseDecades = 0.5;

Figure allanFigure(const std::string& prefix, const GyroLog& g, const AllanDeviation& a, const NoiseCoefficients& c) {
  Figure f;
  f.name = prefix + "gyro_allan";
  f.title = "gyro: overlapping Allan deviation (log-log)";
  f.height = 650;
  Table t;
  t.addColumn("tau_s", a.tau_s);
  for (std::size_t i = 0; i < 3; ++i) {
    auto masked = [&](const std::vector<double>& v) {
      std::vector<double> m = v;
      if (!g.axes[i]) std::fill(m.begin(), m.end(), kNaN);
      return m;
    };
    t.addColumn(std::string("adev_") + kAxis[i] + "_dps", masked(a.adev_dps[i]));
    t.addColumn(std::string("lo_") + kAxis[i] + "_dps", masked(a.lo_dps[i]));
    t.addColumn(std::string("hi_") + kAxis[i] + "_dps", masked(a.hi_dps[i]));
  }
  const std::size_t tab = f.addTable(std::move(t), "", "overlapping Allan deviation: cluster time tau [s], per axis adev and its confidence interval lo, hi [deg/s]");
  Panel p;
  p.xlabel = "cluster time tau [s]";
  p.ylabel = "Allan deviation [deg/s]";
  p.logx = true;
  p.logy = true;
  p.set.push_back("set grid mxtics mytics");
  p.set.push_back("set mxtics 10; set mytics 10");
  // Reference lines: through the angle random walk (mean of the axes that show one) or through
  // the first point; through the rate random walk or the last point.
  double arw_sum = 0.0;
  int arw_n = 0;
  int rrw_n = 0;
  double first = 0.0;
  double last = 0.0;
  int axes = 0;
  for (std::size_t i = 0; i < 3; ++i) {
    if (!g.axes[i] || a.tau_s.empty()) continue;
    ++axes;
    first += a.adev_dps[i].front();
    last += a.adev_dps[i].back();
    if (c.arw_deg_per_sqrt_h[i]) {
      arw_sum += *c.arw_deg_per_sqrt_h[i];
      ++arw_n;
    }
    if (c.rrw_deg_per_h_per_sqrt_h[i]) {
      ++rrw_n;
    }
  }
  for (std::size_t i = 0; i < 3; ++i) {
    if (!g.axes[i]) continue;
    p.curves.push_back({tab, "1:" + std::to_string(2 + 3 * i) + ":" + std::to_string(3 + 3 * i) + ":" + std::to_string(4 + 3 * i),
                        "yerrorlines pt 7 ps 0.5 lw 1.5 " + lc(kAxisColour[i]), std::string("adev ") + kAxis[i]});
  }
  std::string no_lines;
  if (axes > 0) {
    const double tau0 = a.tau_s.front();
    const double tau1 = a.tau_s.back();
    const double decades = std::log10(tau1 / tau0);
    // A slope line says "this region falls (rises) as 1/sqrt(tau)": meaningful only over enough
    // cluster times. The -1/2 line (white noise, the shortest tau) needs the log's tau to span a
    // decade; the +1/2 line (rate random walk, the longest tau) a fitted +1/2 region and half a
    // decade of tau beyond the bias-instability minimum (or two decades of tau when there is no
    // minimum): a line through the last points of a short log means nothing.
    // The axes whose fitted +1/2 region is seen past their own minimum (the mean K of those).
    double rise_sum = 0.0;
    int rise_n = 0;
    for (std::size_t i = 0; i < 3; ++i) {
      if (!g.axes[i] || !c.rrw_deg_per_h_per_sqrt_h[i]) continue;
      const bool seen = c.bias_instability_tau_s[i] ? std::log10(tau1 / *c.bias_instability_tau_s[i]) >= kRiseDecades
                                                    : decades >= 2.0 * kSlopeDecades;
      if (seen) {
        rise_sum += *c.rrw_deg_per_h_per_sqrt_h[i];
        ++rise_n;
      }
    }
    const bool arw_ok = decades >= kSlopeDecades;
    const bool rrw_ok = rise_n > 0;
    if (arw_ok && arw_n > 0) {
      const double n_dps = arw_sum / arw_n / kSqrtSecondsPerHour;  // deg/sqrt(h) -> deg/sqrt(s)
      p.functions.push_back({num(n_dps, 10) + "/sqrt(x)", "lines dt 2 lw 2 lc rgb '#000000'",
                             "slope -1/2: angle random walk N = " + num(arw_sum / arw_n, 4) + " deg/sqrt(h)"});
    } else if (arw_ok) {
      p.functions.push_back({num(first / axes * std::sqrt(tau0), 10) + "/sqrt(x)", "lines dt 2 lw 2 lc rgb '#000000'",
                             "slope -1/2 (through the first point; no -1/2 region found)"});
    }
    if (rrw_ok) {
      const double k = rise_sum / rise_n / 216000.0;  // deg/h/sqrt(h) -> deg/s/sqrt(s)
      p.functions.push_back({num(k, 10) + "*sqrt(x/3)", "lines dt 4 lw 2 lc rgb '#7f7f7f'",
                             "slope +1/2: rate random walk K = " + num(rise_sum / rise_n, 4) + " deg/h/sqrt(h)" +
                                 (rise_n < rrw_n ? " (" + std::to_string(rise_n) + " of the axes)" : "")});
    }
    const std::string span = "tau " + num(tau0, 3) + " - " + num(tau1, 3) + " s";
    if (!arw_ok) no_lines += "no -1/2 line: the cluster times (" + span + ") span less than a decade";
    if (!rrw_ok) {
      if (!no_lines.empty()) no_lines += "; ";
      no_lines += rrw_n == 0 ? "no +1/2 line: no rising +1/2 region (" + span + ")"
                             : "no +1/2 line: the cluster times (" + span + ") reach less than half a decade past the minimum";
    }
    if (!no_lines.empty()) {
      // Under the title, off the data (a double-quoted gnuplot string: \n is a line break).
      p.set.push_back("set title \"" + f.title + "\\n" + no_lines + "\"");
    }
    p.set.push_back("set xrange [" + num(tau0 / 1.5, 8) + ":" + num(tau1 * 1.5, 8) + "]");
    double ymin = std::numeric_limits<double>::infinity();
    double ymax = 0.0;
    for (std::size_t i = 0; i < 3; ++i) {
      if (!g.axes[i]) continue;
      for (std::size_t k = 0; k < a.tau_s.size(); ++k) {
        if (a.lo_dps[i][k] > 0.0) ymin = std::min(ymin, a.lo_dps[i][k]);
        ymax = std::max(ymax, a.hi_dps[i][k]);
      }
    }
    if (std::isfinite(ymin) && ymax > ymin) p.set.push_back("set yrange [" + num(ymin / 2, 8) + ":" + num(ymax * 2, 8) + "]");
  }
  f.panels = {p};
  f.caption = "Allan deviation per axis with its confidence interval. White rate noise (angle "
              "random walk) falls with slope -1/2, a rate random walk rises with slope +1/2; the "
              "flat minimum between them is the bias instability (0.664 B). A slope line is drawn "
              "only where the cluster times span a decade for it." +
              (no_lines.empty() ? std::string() : " Here: " + no_lines + ".");
  return f;
}

Figure gyroScaleFigure(const std::string& prefix, const GyroLog& g, const GyroScale& r, std::size_t max_points) {
  Figure f;
  f.name = prefix + "gyro_rotations";
  f.title = "gyro: rotations (shaded: static), and the integrated bias-corrected angle";
  f.height = 800;
  f.rows = 2;
  const std::size_t n = g.rate_dps.size();
  const std::size_t stride = strideFor(n, max_points);
  std::vector<double> t;
  std::array<std::vector<double>, 3> rate;
  std::array<std::vector<double>, 3> angle;
  Vec3 acc = Vec3::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    if (k > 0) acc += 0.5 * (g.rate_dps[k] + g.rate_dps[k - 1] - 2.0 * r.bias_dps) * (g.t_s[k] - g.t_s[k - 1]);
    if (k % stride != 0) continue;
    t.push_back(g.t_s[k]);
    for (std::size_t i = 0; i < 3; ++i) {
      rate[i].push_back(g.axes[i] ? g.rate_dps[k](static_cast<int>(i)) : kNaN);
      angle[i].push_back(g.axes[i] ? acc(static_cast<int>(i)) : kNaN);
    }
  }
  Table tab;
  tab.addColumn("t_s", t);
  for (std::size_t i = 0; i < 3; ++i) tab.addColumn(std::string("g") + kAxis[i] + "_dps", rate[i]);
  for (std::size_t i = 0; i < 3; ++i) tab.addColumn(std::string("angle_") + kAxis[i] + "_deg", angle[i]);
  const std::size_t ti = f.addTable(std::move(tab), "", "t [s], rate per axis [deg/s], integral of (rate - static bias) dt per axis [deg]" + strideNote(stride));
  Panel p0;
  p0.title = "rate; grey: static segments; labels: K of each rotation";
  p0.xlabel = gyroTimeLabel(g);
  p0.ylabel = "rate [deg/s]";
  int obj = 1;
  for (const SignalSegment& s : r.segmentation.segments) {
    if (!s.is_static || s.end == 0) continue;
    p0.set.push_back("set object " + std::to_string(obj++) + " rect from " + num(g.t_s[s.begin], 10) +
                     ", graph 0 to " + num(g.t_s[s.end - 1], 10) + ", graph 1 behind fc rgb '#e8e8e8' fs solid noborder");
  }
  int lab = 1;
  for (const GyroRotation& q : r.rotations) {
    p0.set.push_back("set label " + std::to_string(lab++) + " " + gpQuote(std::string(kAxis[q.axis]) + " K=" + num(q.scale, 4)) +
                     " at " + num(0.5 * (q.t_begin_s + q.t_end_s), 10) + ", graph 0.95 center font ',9'");
  }
  for (std::size_t i = 0; i < 3; ++i) {
    if (g.axes[i]) p0.curves.push_back({ti, "1:" + std::to_string(2 + i), "lines lw 1 " + lc(kAxisColour[i]), std::string("g") + kAxis[i]});
  }
  Panel p1;
  p1.title = "integrated angle with the static bias removed";
  p1.xlabel = gyroTimeLabel(g);
  p1.ylabel = "angle [deg]";
  for (std::size_t i = 0; i < 3; ++i) {
    if (g.axes[i]) p1.curves.push_back({ti, "1:" + std::to_string(5 + i), "lines lw 2 " + lc(kAxisColour[i]), std::string("angle ") + kAxis[i]});
  }
  f.panels = {p0, p1};
  f.caption = "Static and moving segments found automatically (shaded: static); each rotation's "
              "bias-corrected rate is integrated and compared with the known angle: K = known / "
              "integrated.";
  return f;
}

Result<Section, std::string> gyroSection(const std::string& path, const hw::SampleLog& log,
                                         const std::array<bool, 3>& axes, const std::string& prefix,
                                         const ReportOptions& o) {
  auto gl = gyroLog(path, log, axes, o);
  if (!gl) return Unexpected{gl.error()};
  const GyroLog& g = gl.value();
  Section sec;
  sec.kind = "gyro";
  sec.heading = path + " (gyro log)";
  const double duration = static_cast<double>(g.rate_dps.size()) * g.dt_s;
  sec.html().paragraph(path + ": " + std::to_string(g.rate_dps.size()) + " gyro samples; " + log.drops.summary() +
                       "; " + num(1.0 / g.dt_s, 5) + " Hz (" + g.rate_source + "), " + num(duration, 5) + " s.");
  if (!o.angles_deg.empty()) {
    GyroScaleOptions so;
    if (o.angles_deg.size() == 1) so.angle_deg = o.angles_deg.front();
    else so.angle_sequence_deg = o.angles_deg;
    if (o.min_static_s) so.segments.min_static_s = *o.min_static_s;
    auto sc = gyroScaleFromRotations(g.rate_dps, g.t_s, so);
    if (!sc) return Unexpected{path + ": " + sc.error()};
    const GyroScale& r = sc.value();
    HtmlTable t;
    t.caption = "scale factor by angle integration (true rate = K (reading - bias)); bias of the static samples " +
                num(r.bias_dps(0)) + ", " + num(r.bias_dps(1)) + ", " + num(r.bias_dps(2)) + " deg/s";
    t.header = {"axis", "t [s]", "known angle [deg]", "integrated [deg]", "K", "K std", "peak rate [deg/s]"};
    for (const GyroRotation& q : r.rotations) {
      t.rows.push_back({kAxis[q.axis], num(q.t_begin_s, 5) + " - " + num(q.t_end_s, 5), num(q.angle_deg), num(q.integrated_deg, 5),
                        num(q.scale, 5), num(q.scale_std, 2), num(q.peak_rate_dps, 4)});
    }
    for (const GyroRotation& q : r.ignored) {
      t.rows.push_back({std::string("ignored ") + kAxis[q.axis], num(q.t_begin_s, 5) + " - " + num(q.t_end_s, 5), "-",
                        num(q.integrated_deg, 5), "-", "-", num(q.peak_rate_dps, 4)});
    }
    sec.html().table(t);
    HtmlTable k;
    k.caption = "K per axis (mean of its rotations)";
    k.header = {"axis", "K"};
    for (std::size_t i = 0; i < 3; ++i) k.rows.push_back({kAxis[i], axisCell(g.axes, i, r.scale[i], 5)});
    sec.html().table(k);
    sec.addFigure(gyroScaleFigure(prefix, g, r, o.max_points));
    if (!r.rotations.empty()) sec.addFigure(scaleSpeedFigure(prefix, r));
    return sec;
  }
  // Stationary: bias, drift, Allan deviation.
  GyroBiasOptions bo;
  bo.skip_s = o.skip_s;
  bo.window_s = 0.0;
  auto bias = estimateGyroBias(g.rate_dps, g.dt_s, bo);
  if (!bias) return Unexpected{path + ": " + bias.error()};
  GyroDriftOptions dopt;
  dopt.skip_s = o.skip_s;
  const double usable = duration - o.skip_s;
  dopt.window_s = o.window_s.value_or(usable >= 1200.0 ? 60.0 : std::max(usable / 20.0, 2.0 * g.dt_s));
  dopt.reference_s = o.reference_s.value_or(std::min(10.0, usable / 2.0));
  auto drift = analyseGyroDrift(g.rate_dps, g.dt_s, dopt);
  std::string drift_note;
  if (!drift) drift_note = "drift: " + drift.error();
  const std::size_t first = static_cast<std::size_t>(std::llround(o.skip_s / g.dt_s));
  AllanOptions ao;
  std::optional<AllanDeviation> allan;
  NoiseCoefficients coef;
  std::string allan_note;
  if (first < g.rate_dps.size()) {
    auto ad = allanDeviation(std::span<const Vec3>(g.rate_dps).subspan(first), g.dt_s, ao);
    if (ad) {
      allan = ad.value();
      coef = fitNoiseCoefficients(*allan, ao);
    } else {
      allan_note = "Allan deviation: " + ad.error();
    }
  }
  HtmlTable t;
  t.caption = "gyro characterisation per axis (after skipping " + num(o.skip_s, 4) + " s)";
  t.header = {"axis", "bias [deg/s]", "std error", "sample std", "drift [deg/h]", "ARW [deg/sqrt(h)]",
              "bias instability [deg/h]", "at tau [s]", "RRW [deg/h/sqrt(h)]"};
  for (std::size_t i = 0; i < 3; ++i) {
    if (!g.axes[i]) continue;
    const int j = static_cast<int>(i);
    t.rows.push_back({kAxis[i], num(bias.value().bias_dps(j)), num(bias.value().stderr_dps(j), 3), num(bias.value().std_dps(j), 4),
                      drift ? num(drift.value().drift_deg_per_h(j), 4) : "-", axisCell(g.axes, i, coef.arw_deg_per_sqrt_h[i], 4),
                      axisCell(g.axes, i, coef.bias_instability_deg_per_h[i], 4), axisCell(g.axes, i, coef.bias_instability_tau_s[i], 4),
                      axisCell(g.axes, i, coef.rrw_deg_per_h_per_sqrt_h[i], 4)});
  }
  sec.html().table(t);
  sec.html().paragraph("Drift: moving mean over " + num(dopt.window_s, 4) + " s windows, bias of the first " +
                       num(dopt.reference_s, 4) + " s subtracted. '-': not shown by the data (no -1/2 or "
                       "+1/2 slope region, or no minimum)." +
                       (drift_note.empty() ? std::string() : " " + drift_note + ".") +
                       (allan_note.empty() ? std::string() : " " + allan_note + "."));
  sec.addFigure(gyroRateFigure(prefix, g, drift ? &drift.value() : nullptr, o.max_points));
  if (drift) sec.addFigure(gyroDriftFigure(prefix, g, drift.value(), dopt.reference_s));
  if (allan) sec.addFigure(allanFigure(prefix, g, *allan, coef));
  return sec;
}

/// Which gyro axes --columns names (all three when the file has a header).
std::array<bool, 3> gyroAxesOf(const hw::CsvOptions& csv) {
  if (csv.columns.empty()) return {true, true, true};
  std::array<bool, 3> a{false, false, false};
  for (const std::string& c : csv.columns) {
    const auto col = hw::columnFromName(c);
    if (col == hw::Column::gx) a[0] = true;
    if (col == hw::Column::gy) a[1] = true;
    if (col == hw::Column::gz) a[2] = true;
  }
  return a;
}

}  // namespace

Result<Section, std::string> buildSection(const std::string& path, const std::string& prefix,
                                          const ReportOptions& o) {
  if (o.kind == "trace" || (o.kind == "auto" && isTraceHeader(firstDataLine(path)))) {
    return traceSection(path, prefix);
  }
  if (o.kind == "2d" || (o.kind == "auto" && isPlaneLog(path, o.input))) return planeSection(path, prefix, o);
  auto csv = csvOptions(o.input);
  if (!csv) return Unexpected{csv.error()};
  const std::array<bool, 3> axes = gyroAxesOf(csv.value());
  const bool some_gyro = axes[0] || axes[1] || axes[2];
  if (!csv.value().columns.empty() && some_gyro && !(axes[0] && axes[1] && axes[2])) {
    csv.value().partial_axes = true;  // a one-axis capture ('reading, 0' files)
  }
  auto log = loadSamples(path, csv.value());
  if (!log) return Unexpected{log.error()};
  const std::uint8_t ch = log.value().channels;
  const bool has_gyro = (ch & static_cast<std::uint8_t>(Channel::gyro)) != 0;
  const bool has_am = (ch & (static_cast<std::uint8_t>(Channel::accel) | static_cast<std::uint8_t>(Channel::mag))) != 0;
  std::string kind = o.kind;
  if (kind == "auto") {
    kind = has_am ? "samples" : "gyro";
    if (has_am && has_gyro && o.angles_deg.empty()) {
      // A 9-DOF log that never turns is a gyro log (stationary).
      std::vector<Vec3> g;
      for (const Sample& s : log.value().samples) g.push_back(s.gyro_dps);
      StaticSegmentOptions so;
      so.rate_mode = true;
      auto seg = detectStaticSegments(g, o.rate_hz.value_or(50.0), so);
      if (seg && seg.value().staticCount() >= 9 * g.size() / 10) kind = "gyro";
    } else if (has_gyro && !o.angles_deg.empty()) {
      kind = "gyro";
    }
  }
  if (kind == "gyro") return gyroSection(path, log.value(), axes, prefix, o);
  if (!has_am) {
    return Unexpected{path + " has neither accelerometer (ax,ay,az) nor magnetometer (mx,my,mz) "
                             "columns; a gyro log needs --kind gyro or gyro columns"};
  }
  return samplesSection(path, log.value(), prefix, o);
}


void Section::addFigure(Figure f) {
  flush();
  figures.push_back(std::move(f));
  blocks.push_back({std::string(), static_cast<int>(figures.size()) - 1});
}

void Section::addFile(std::string name, std::string content, std::string label) {
  file_labels.emplace_back(name, std::move(label));
  files.emplace_back(std::move(name), std::move(content));
}

void Section::flush() {
  if (!current_.body().empty()) {
    blocks.push_back({current_.body(), -1});
    current_ = HtmlBuilder();
  }
}

}  // namespace imucal::app::report
