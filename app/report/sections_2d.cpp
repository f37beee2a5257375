#include "sections_2d.hpp"

#include <imucal/estimator/ellipse2d.hpp>
#include <imucal/estimator/units.hpp>

#include <cmath>
#include <cstdio>

#include "plane2d.hpp"
#include "wording.hpp"

namespace imucal::app::report {

namespace {

constexpr std::size_t kMaxCloudPoints = 4000;

std::string lcRgb(const char* c) { return std::string("lc rgb '") + c + "'"; }

std::size_t strideOf(std::size_t n, std::size_t max) { return max == 0 || n <= max ? 1 : (n + max - 1) / max; }

std::string strideText(std::size_t stride) {
  return stride == 1 ? std::string() : " (every " + ordinal(stride) + " point plotted)";
}

}  // namespace

Result<Section, std::string> planeSection(const std::string& path, const std::string& prefix,
                                          const ReportOptions& o) {
  PlaneRequest rq;
  if (o.sensor != "all") rq.sensor = o.sensor;
  auto pts = loadPlanePoints(path, o.input, rq);
  if (!pts) return Unexpected{pts.error()};
  const PlanePoints& pp = pts.value();
  const double R = o.radius.value_or(1.0);
  const std::string u = pp.unit().empty() ? std::string("file unit") : pp.unit();
  const std::string ax0 = pp.generic ? "x" : std::string(1, pp.sensor == Sensor::accel ? 'a' : 'm') + char('x' + pp.axis0);
  const std::string ax1 = pp.generic ? "y" : std::string(1, pp.sensor == Sensor::accel ? 'a' : 'm') + char('x' + pp.axis1);
  auto axis = fitAxisAlignedEllipse(pp.p, R);
  if (!axis) return Unexpected{path + ": the two-step least squares of the 2D points failed: " + axis.error().message};
  const AxisAlignedEllipseFit& f = axis.value();
  auto conic = fitConicEllipse(pp.p, R);

  Section sec;
  sec.kind = "2d";
  sec.heading = path + " (2D: " + pp.columns + ")";
  sec.html().paragraph(
      "A 2D file (" + pp.columns + ", " + counted(pp.p.size(), "point") + "): the lab's two-step least squares of "
      "(x - x0)^2/a^2 + (y - y0)^2/b^2 = R^2 with R = " + num(R) + " " + u +
      (o.radius ? std::string() : std::string(" (the default; give the vector's length with --radius)")) +
      ", and a general conic for a rotated ellipse (as imucal fit2d prints them).");
  HtmlTable t;
  t.caption = "2D fits (corrected = A2 (p - centre)); the arc is how much of the fitted ellipse the points cover";
  t.header = {"fit", "x0 [" + u + "]", "y0 [" + u + "]", "a", "b", "rotation [deg]", "arc [deg]", "norm std after [R units]"};
  const NormComparison2d na = compareNorms(pp.p, f.calibration());
  t.rows.push_back({"two-step", num(f.centre(0)), num(f.centre(1)), num(f.a), num(f.b), "0", num(f.arc_deg, 4),
                    num(na.after.std, 4)});
  std::optional<NormComparison2d> nc;
  if (conic) {
    const ConicEllipseFit& c = conic.value();
    nc = compareNorms(pp.p, c.calibration());
    t.rows.push_back({"conic", num(c.centre(0)), num(c.centre(1)), num(c.semi_axes(0) / R) + " (major)",
                      num(c.semi_axes(1) / R) + " (minor)", num(c.angle * kRadToDeg, 4), num(c.arc_deg, 4),
                      num(nc->after.std, 4)});
  }
  sec.html().table(t);
  if (!conic) sec.html().paragraph("The general conic fit failed: " + conic.error().message + ".");
  if (f.arc_deg < kMinDeterminingArcDeg) {
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "Warning: the points cover only %.0f deg of the fitted ellipse (at least %.0f deg determine it): "
                  "the centre and scales are not determined by these points.",
                  f.arc_deg, kMinDeterminingArcDeg);
    sec.html().paragraph(buf);
  }

  // Points before and after, with the circle of radius R.
  const std::size_t stride = strideOf(pp.p.size(), kMaxCloudPoints);
  Table tb;
  {
    std::vector<double> x, y, cx, cy, kx, ky;
    for (std::size_t i = 0; i < pp.p.size(); i += stride) {
      x.push_back(pp.p[i](0));
      y.push_back(pp.p[i](1));
      const Vec2 c = f.calibration().correct(pp.p[i]);
      cx.push_back(c(0));
      cy.push_back(c(1));
      const Vec2 k = conic ? conic.value().calibration().correct(pp.p[i]) : Vec2(NAN, NAN);
      kx.push_back(k(0));
      ky.push_back(k(1));
    }
    tb.addColumn(ax0 + "_" + u, x);
    tb.addColumn(ax1 + "_" + u, y);
    tb.addColumn("two_step_x", cx);
    tb.addColumn("two_step_y", cy);
    tb.addColumn("conic_x", kx);
    tb.addColumn("conic_y", ky);
  }
  Figure pf;
  pf.name = prefix + "points_2d";
  pf.title = "2D points before and after calibration, with the circle of radius R = " + num(R);
  pf.width = 1350;
  pf.height = 500;
  pf.cols = 3;
  const std::size_t tp = pf.addTable(std::move(tb), "",
                                     "raw points [" + u + "] and corrected A2 (p - centre) [R units] of the two-step "
                                     "and the conic fit" + strideText(stride));
  const std::string r = num(R, 12);
  {
    Panel p;
    p.title = "before: the raw points" + strideText(stride);
    p.xlabel = ax0 + " [" + u + "]";
    p.ylabel = ax1 + " [" + u + "]";
    p.equal_axes = true;
    p.parametric = true;
    p.set.push_back("set key below horizontal");
    // One span on both axes, holding the points, the fitted ellipse and the circle, so that the
    // ellipse's shape shows as it is (gnuplot's own ranges round each axis to different steps).
    Vec2 lo(-R, -R), hi(R, R);
    for (const Vec2& q : pp.p) {
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
    const Vec2 half_axes(f.a * R, f.b * R);
    lo = lo.cwiseMin(f.centre - half_axes);
    hi = hi.cwiseMax(f.centre + half_axes);
    const double span = 1.1 * (hi - lo).maxCoeff();
    const Vec2 mid = 0.5 * (lo + hi);
    p.set.push_back("set xrange [" + num(mid(0) - span / 2, 12) + ":" + num(mid(0) + span / 2, 12) + "]");
    p.set.push_back("set yrange [" + num(mid(1) - span / 2, 12) + ":" + num(mid(1) + span / 2, 12) + "]");
    p.curves.push_back({tp, "1:2", "points pt 7 ps 0.3 lc rgb '#80555555'", "raw"});
    p.functions.push_back({num(f.centre(0), 12) + " + " + num(f.a * R, 12) + "*cos(t), " + num(f.centre(1), 12) +
                               " + " + num(f.b * R, 12) + "*sin(t)",
                           "lines lw 1.5 " + lcRgb("#1f77b4"), "two-step ellipse"});
    p.functions.push_back({r + "*cos(t), " + r + "*sin(t)", "lines dt 2 lw 1.5 " + lcRgb("#d62728"), "circle R"});
    pf.panels.push_back(std::move(p));
  }
  for (int k = 0; k < 2; ++k) {
    Panel p;
    p.title = k == 0 ? "after: two-step least squares" : "after: general conic";
    if (k == 1 && !conic) p.title += " (failed)";
    p.xlabel = "x [R units]";
    p.ylabel = "y [R units]";
    p.equal_axes = true;
    p.parametric = true;
    p.set.push_back("set key below horizontal");
    if (k == 0 || conic) {
      p.curves.push_back({tp, k == 0 ? "3:4" : "5:6",
                          std::string("points pt 7 ps 0.3 lc rgb '") + (k == 0 ? "#801f77b4" : "#802ca02c") + "'",
                          "corrected"});
    }
    p.functions.push_back({r + "*cos(t), " + r + "*sin(t)", "lines lw 1.5 " + lcRgb("#d62728"), "circle R"});
    pf.panels.push_back(std::move(p));
  }
  pf.caption = "Left: the raw 2D points with the fitted two-step ellipse (blue) and the circle of radius R about the "
               "origin (red, dashed): the offset is the null shift, the elongation the scale factors. Middle and "
               "right: the points corrected by each fit lie on the circle of radius R.";
  sec.addFigure(std::move(pf));

  // The norm before and after.
  Table tn;
  {
    std::vector<double> tt, before, after, after_c;
    for (std::size_t i = 0; i < pp.p.size(); i += stride) {
      tt.push_back(pp.t_s[i] - pp.t_s.front());
      before.push_back(pp.p[i].norm());
      after.push_back(f.calibration().correct(pp.p[i]).norm());
      after_c.push_back(conic ? conic.value().calibration().correct(pp.p[i]).norm() : NAN);
    }
    tn.addColumn("t_s", tt);
    tn.addColumn("raw_norm_" + u, before);
    tn.addColumn("two_step_norm", after);
    tn.addColumn("conic_norm", after_c);
  }
  Figure nf;
  nf.name = prefix + "norm_2d";
  nf.title = "2D: the norm before and after calibration";
  nf.height = 800;
  nf.rows = 2;
  const std::size_t tnn = nf.addTable(std::move(tn), "",
                                      "|p| of the raw points [" + u + "] and |A2 (p - centre)| of each fit [R units], "
                                      "t [s]" + strideText(stride));
  const std::string tlabel = pp.has_time ? "t [s] (from the file's time column)" : "t [s] (point index / 50 Hz)";
  Panel b;
  b.title = "before: |p| (mean " + num(na.before.mean, 4) + ", std " + num(na.before.std, 4) + " " + u + ")";
  b.xlabel = tlabel;
  b.ylabel = "|p| [" + u + "]";
  b.set.push_back("set key below horizontal");
  b.curves.push_back({tnn, "1:2", "points pt 7 ps 0.3 lc rgb '#555555'", "raw"});
  b.functions.push_back({r, "lines dt 2 lw 1.5 lc rgb '#000000'", "R"});
  Panel a;
  a.title = "after: |A2 (p - centre)|";
  a.xlabel = tlabel;
  a.ylabel = "|corrected| [R units]";
  a.set.push_back("set key below horizontal");
  a.curves.push_back({tnn, "1:3", "points pt 7 ps 0.3 lc rgb '#1f77b4'", "two-step (std " + num(na.after.std, 4) + ")"});
  if (nc) a.curves.push_back({tnn, "1:4", "points pt 7 ps 0.3 lc rgb '#2ca02c'", "conic (std " + num(nc->after.std, 4) + ")"});
  a.functions.push_back({r, "lines dt 2 lw 1.5 lc rgb '#000000'", "R"});
  nf.panels = {b, a};
  nf.caption = "Top: the length of every raw 2D point; on an ellipse it swings with the direction. Bottom: after "
               "the calibration it stays at R (dashed) up to the noise (the lab's Part 3, step 6).";
  sec.addFigure(std::move(nf));
  return sec;
}

}  // namespace imucal::app::report
