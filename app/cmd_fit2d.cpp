// imucal fit2d FILE --radius R : the lab's 2D ellipse calibration (Part 3).
#include <imucal/estimator/ellipse2d.hpp>
#include <imucal/estimator/units.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <numbers>
#include <optional>

#include "commands.hpp"
#include "input.hpp"
#include "json_io.hpp"
#include "plane2d.hpp"

namespace imucal::app {

namespace {

struct Fit2dArgs {
  std::string file;
  std::optional<double> radius;
  std::optional<std::string> sensor;
  std::optional<std::string> plane;
  std::string truth;
  std::string out;
  bool json = false;
  bool force = false;  // --force: --out writes a fit the arc does not determine
  InputOptions input;
};

void printNorms(const char* label, const NormStats& s) {
  std::printf("  %-22s mean %12.6f   std %12.6f   min %12.6f   max %12.6f\n", label, s.mean, s.std,
              s.min, s.max);
}

Json normJson(const NormStats& s) {
  return {{"mean", s.mean}, {"std", s.std}, {"min", s.min}, {"max", s.max}};
}

Json mat2Json(const Mat2& m) { return Json::array({{m(0, 0), m(0, 1)}, {m(1, 0), m(1, 1)}}); }

/// The warning of a fit whose points do not determine it (kMinDeterminingArcDeg).
std::string arcWarning(const char* fit, double arc_deg) {
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "%s: the points cover only %.0f deg of the fitted ellipse (at least %.0f deg "
                "determine it): its centre and scales are not determined by these points and can be "
                "far off even where the corrected norms look good; turn the sensor through a full "
                "circle",
                fit, arc_deg, kMinDeterminingArcDeg);
  return buf;
}

/// The conic's major and minor semi-axes and the angle of the major axis of the truth.
struct TruthConic {
  Vec2 semi_axes;
  double angle_rad;
};
TruthConic truthConic(const Ellipse2dTruthFile& t) {
  double angle = t.rotation_rad;
  Vec2 s(t.a * t.radius, t.b * t.radius);
  if (s(1) > s(0)) {
    std::swap(s(0), s(1));
    angle += std::numbers::pi / 2;
  }
  angle = std::remainder(angle, std::numbers::pi);  // (−π/2, π/2]
  if (angle <= -std::numbers::pi / 2) angle += std::numbers::pi;
  return {s, angle};
}

int runFit2d(const Fit2dArgs& a) {
  std::optional<Ellipse2dTruthFile> truth;
  if (!a.truth.empty()) {
    auto t = readEllipse2dTruth(a.truth);
    if (!t) {
      std::cerr << "imucal fit2d: --truth: " << t.error() << '\n';
      return kExitFailed;
    }
    truth = t.value();
  }
  if (!a.radius && !truth) {
    std::cerr << "imucal fit2d: --radius is required (the length R of the corrected vectors, e.g. "
                 "the horizontal field in uT, or 1), unless --truth gives it\n";
    return kExitUsage;
  }
  const double radius = a.radius ? *a.radius : truth->radius;
  if (std::string why = outputClash({{"FILE", a.file}, {"--truth", a.truth}}, {{"--out", a.out}}); !why.empty()) {
    std::cerr << "imucal fit2d: " << why << '\n';
    return kExitUsage;
  }
  if (std::string why = checkOutputWritable({{"--out", a.out}}); !why.empty()) {
    std::cerr << "imucal fit2d: " << why << '\n';
    return kExitUsage;
  }
  auto pts = loadPlanePoints(a.file, a.input, {a.sensor, a.plane});
  if (!pts) {
    std::cerr << "imucal fit2d: " << pts.error() << '\n';
    return kExitFailed;
  }
  const PlanePoints& pp = pts.value();
  const std::vector<Vec2>& p = pp.p;
  const std::string u = pp.unit();
  const std::string us = u.empty() ? std::string() : " " + u;  // " uT" after a number
  const std::string what = pp.generic ? std::string("columns x, y")
                                      : std::string(name(pp.sensor)) + ", " + pp.plane() + " plane (" + pp.columns + ")";
  if (truth && a.radius && std::abs(*a.radius - truth->radius) > 1e-12 * truth->radius) {
    std::cerr << "imucal fit2d: note: --radius " << *a.radius << " differs from the truth's R = " << truth->radius
              << "; the truth's a and b are compared as a*R_truth/R\n";
  }

  Json j{{"format", "imucal.fit2d/1"},
         {"file", a.file},
         {"columns", pp.columns},
         {"sensor", pp.generic ? Json(nullptr) : Json(name(pp.sensor))},
         {"plane", pp.plane()},
         {"unit", u.empty() ? Json("the file's") : Json(u)},
         {"points", p.size()},
         {"radius", radius},
         {"model", "corrected = A2 (p - centre), |corrected| = radius"}};
  int rc = kExitOk;
  bool two_step_determined = false;  // the lab's fit, the one --out is for, covers enough arc
  std::vector<std::string> warnings;
  if (!a.json) std::printf("%s, %zu points, radius R = %g%s\n", what.c_str(), p.size(), radius, us.c_str());

  auto axis = fitAxisAlignedEllipse(p, radius);
  auto conic = fitConicEllipse(p, radius);
  if (!axis) {
    std::cerr << "imucal fit2d: two-step least squares failed: " << axis.error().message
              << (axis.error().code == FitError::Code::not_an_ellipsoid
                      ? " (points on a short noisy arc often fit a hyperbola best: do they cover a full turn?)"
                      : "")
              << '\n';
    rc = kExitFailed;
    j["two_step"] = {{"error", axis.error().message}};
  } else {
    const AxisAlignedEllipseFit& f = axis.value();
    const NormComparison2d n = compareNorms(p, f.calibration());
    const Eigen::Vector4d& k = f.coefficients;
    const bool determined = f.arc_deg >= kMinDeterminingArcDeg;
    two_step_determined = determined;
    if (!determined) warnings.push_back(arcWarning("two-step least squares", f.arc_deg));
    j["two_step"] = {
        {"equation", "(x-x0)^2/a^2 + (y-y0)^2/b^2 = R^2"},
        {"least_squares", "x^2 + A*y^2 + B*x + C*y + D = 0: rows [y_i^2, x_i, y_i, 1] * (A, B, C, D) = -x_i^2"},
        {"ls_vector", {{"A", k(0)}, {"B", k(1)}, {"C", k(2)}, {"D", k(3)}}},
        {"x0", f.centre(0)},
        {"y0", f.centre(1)},
        {"a", f.a},
        {"b", f.b},
        {"std", {{"x0", f.param_std(0)}, {"y0", f.param_std(1)}, {"a", f.param_std(2)}, {"b", f.param_std(3)}}},
        {"centre", {f.centre(0), f.centre(1)}},
        {"semi_axes", {f.semiAxes()(0), f.semiAxes()(1)}},
        {"A2", mat2Json(f.calibration().A)},
        {"arc_deg", f.arc_deg},
        {"determined", determined},
        {"residual_rms", f.residual_rms},
        {"norm_before", normJson(n.before)},
        {"norm_after", normJson(n.after)}};
    if (!a.json) {
      std::printf(
          "two-step least squares, (x-x0)^2/a^2 + (y-y0)^2/b^2 = R^2:\n"
          "  step 1, x^2 + A y^2 + B x + C y + D = 0 for every point: the least squares of\n"
          "    [y_i^2  x_i  y_i  1] (A, B, C, D)' = -x_i^2  gives  (A, B, C, D) = (%.6g, %.6g, %.6g, %.6g)\n"
          "  step 2:\n"
          "  x0 = %.6f%s   y0 = %.6f%s   a = %.6f   b = %.6f   (semi-axes %.6f, %.6f%s)\n"
          "    (from x0 = -B/2, y0 = -C/(2A), a = sqrt(x0^2 + A y0^2 - D)/R, b = a/sqrt(A))\n"
          "  std   x0 %.6f%s   y0 %.6f%s   a %.6f   b %.6f   (least-squares covariance, without the algebraic fit's O(sigma^2) bias)\n"
          "  the points cover %.0f deg of the fitted ellipse\n",
          k(0), k(1), k(2), k(3), f.centre(0), us.c_str(), f.centre(1), us.c_str(), f.a, f.b, f.semiAxes()(0),
          f.semiAxes()(1), us.c_str(), f.param_std(0), us.c_str(), f.param_std(1), us.c_str(), f.param_std(2),
          f.param_std(3), f.arc_deg);
      printNorms(("before [" + (u.empty() ? std::string("file unit") : u) + "]").c_str(), n.before);
      printNorms("after [R units]", n.after);
    }
    if (truth) {
      const double ta = truth->a * truth->radius / radius;
      const double tb = truth->b * truth->radius / radius;
      const Eigen::Vector4d err(f.centre(0) - truth->x0, f.centre(1) - truth->y0, f.a - ta, f.b - tb);
      j["two_step"]["error"] = {{"x0", err(0)}, {"y0", err(1)}, {"a", err(2)}, {"b", err(3)}};
      if (!a.json) {
        std::printf("  truth x0 = %.6f%s   y0 = %.6f%s   a = %.6f   b = %.6f\n"
                    "  error    %+.6f%s        %+.6f%s        %+.6f       %+.6f   (fit - truth)\n",
                    truth->x0, us.c_str(), truth->y0, us.c_str(), ta, tb, err(0), us.c_str(), err(1), us.c_str(),
                    err(2), err(3));
        if (std::abs(truth->rotation_rad) > 1e-12) {
          std::printf("  (the truth is rotated by %.3f deg: the two-step fit has no rotation; see the conic fit)\n",
                      truth->rotation_rad * kRadToDeg);
        }
      }
    }
  }

  if (!conic) {
    // The lab's method is the two-step fit; the conic's failure (a short noisy arc) is said, and
    // is an error only when the two-step fit failed too.
    std::cerr << "imucal fit2d: general conic fit: " << conic.error().message << '\n';
    j["conic"] = {{"error", conic.error().message}};
  } else {
    const ConicEllipseFit& f = conic.value();
    const NormComparison2d n = compareNorms(p, f.calibration());
    // A conic may hug a short arc with a small wrong ellipse that the points seem to go around
    // (on a 120 deg arc: 237 deg of it, with twice the two-step fit's residual); the arc about the
    // two-step fit's centre then still tells.
    const double two_step_arc = axis ? axis.value().arc_deg : f.arc_deg;
    const bool determined = std::min(f.arc_deg, two_step_arc) >= kMinDeterminingArcDeg;
    if (f.arc_deg < kMinDeterminingArcDeg) {
      warnings.push_back(arcWarning("general conic", f.arc_deg));
    } else if (!determined) {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "general conic: the points cover %.0f deg of the conic but only %.0f deg about the two-step "
                    "fit's centre: the conic is not determined either",
                    f.arc_deg, two_step_arc);
      warnings.push_back(buf);
    }
    j["conic"] = {{"equation", "a x^2 + b xy + c y^2 + d x + e y + f = 0, 4ac - b^2 > 0"},
                  {"centre", {f.centre(0), f.centre(1)}},
                  {"semi_axes", {f.semi_axes(0), f.semi_axes(1)}},
                  {"rotation_deg", f.angle * kRadToDeg},
                  {"A2", mat2Json(f.A2)},
                  {"conic", {f.conic(0), f.conic(1), f.conic(2), f.conic(3), f.conic(4), f.conic(5)}},
                  {"arc_deg", f.arc_deg},
                  {"determined", determined},
                  {"residual_rms", f.residual_rms},
                  {"norm_after", normJson(n.after)}};
    if (!a.json) {
      std::printf(
          "general conic (rotated ellipse, cross-coupling):\n"
          "  centre = (%.6f, %.6f)%s   semi-axes = (%.6f, %.6f)%s   angle = %.4f deg\n"
          "  corrected = A2 (p - centre), A2 = [[%.6g, %.6g], [%.6g, %.6g]]\n"
          "  the points cover %.0f deg of the fitted ellipse\n",
          f.centre(0), f.centre(1), us.c_str(), f.semi_axes(0), f.semi_axes(1), us.c_str(), f.angle * kRadToDeg,
          f.A2(0, 0), f.A2(0, 1), f.A2(1, 0), f.A2(1, 1), f.arc_deg);
      printNorms("after [R units]", n.after);
    }
    if (truth) {
      const TruthConic tc = truthConic(*truth);
      double dangle = std::remainder(f.angle - tc.angle_rad, std::numbers::pi);
      j["conic"]["error"] = {{"centre", {f.centre(0) - truth->x0, f.centre(1) - truth->y0}},
                             {"semi_axes", {f.semi_axes(0) - tc.semi_axes(0), f.semi_axes(1) - tc.semi_axes(1)}},
                             {"rotation_deg", dangle * kRadToDeg}};
      if (!a.json) {
        std::printf("  truth centre = (%.6f, %.6f)   semi-axes = (%.6f, %.6f)   angle = %.4f deg\n"
                    "  error         (%+.6f, %+.6f)               (%+.6f, %+.6f)           %+.4f deg\n",
                    truth->x0, truth->y0, tc.semi_axes(0), tc.semi_axes(1), tc.angle_rad * kRadToDeg,
                    f.centre(0) - truth->x0, f.centre(1) - truth->y0, f.semi_axes(0) - tc.semi_axes(0),
                    f.semi_axes(1) - tc.semi_axes(1), dangle * kRadToDeg);
      }
    }
  }
  if (truth) {
    j["truth"] = {{"file", a.truth}, {"x0", truth->x0}, {"y0", truth->y0}, {"a", truth->a}, {"b", truth->b},
                  {"rotation_deg", truth->rotation_rad * kRadToDeg}, {"radius", truth->radius},
                  {"noise_sigma", truth->noise_sigma}};
    if (truth->arc_deg) j["truth"]["arc_deg"] = *truth->arc_deg;
  }
  j["warnings"] = warnings;
  for (const std::string& w : warnings) std::cerr << "imucal fit2d: warning: " << w << '\n';
  if (a.json) std::cout << dumpJson(j, 2) << '\n';
  if (!a.out.empty() && rc != kExitOk) {
    std::cerr << "imucal fit2d: not writing " << a.out << ": the fit failed\n";
  } else if (!a.out.empty() && !two_step_determined && !a.force) {
    std::cerr << "imucal fit2d: not writing " << a.out << ": the points do not determine the ellipse (the "
              << "warning above); --force writes it anyway\n";
    return kExitFailed;
  } else if (!a.out.empty()) {
    if (auto ok = writeFileAtomically(a.out, dumpJson(j, 2) + "\n"); !ok) {
      std::cerr << "imucal fit2d: " << ok.error() << '\n';
      return kExitFailed;
    }
    std::cerr << "wrote " << a.out << '\n';
  }
  return rc;
}

}  // namespace

Command addFit2dCommand(CLI::App& root) {
  auto a = std::make_shared<Fit2dArgs>();
  CLI::App* cmd = root.add_subcommand(
      "fit2d",
      "2D ellipse calibration of two axes of a sensor (the lab's Part 3; e.g. a compass turned "
      "in the horizontal plane): the two-step least squares with R known (prints the "
      "least-squares vector (A, B, C, D) and the x0, y0, a, b extracted from it), and a general "
      "conic fit for a rotated ellipse; the norm mean/std before and after, and a warning when "
      "the points cover too short an arc to determine the ellipse. The two columns: a header "
      "x,y or two axes of one sensor (mx,my), --columns x,y for a headerless file, or --plane of "
      "a three-axis file");
  cmd->add_option("FILE", a->file, "Sample file (CSV)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--radius", a->radius,
                  "R: the length the corrected 2D vectors should have, in the points' unit (e.g. "
                  "the horizontal field in uT, or 1; 1e-9..1e9); default: the --truth's R")
      ->check(finitePositive() & finiteRange(1e-9, 1e9));
  cmd->add_option("--sensor", a->sensor,
                  "accel or mag (default: the sensor the columns name, else mag)")
      ->check(CLI::IsMember({"accel", "mag"}));
  cmd->add_option("--plane", a->plane,
                  "The two axes of a three-axis file: xy, xz or yz (default xy; a file with two "
                  "axes of a sensor gives them)")
      ->check(CLI::IsMember({"xy", "xz", "yz"}));
  cmd->add_option("--truth", a->truth,
                  "Truth of 'imucal simulate --case ellipse2d --truth': prints it and the error of "
                  "each fit (and gives R when --radius is not given)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out,
                  "Write the 2D calibration as JSON (imucal.fit2d/1: x0, y0, a, b, A2 and centre "
                  "of the two-step fit; centre, semi-axes, rotation and A2 of the conic; R)");
  cmd->add_flag("--json", a->json, "Print the result as JSON (the --out file's content) instead of text");
  cmd->add_flag("--force", a->force,
                "--out: write a fit whose points cover too short an arc to determine it (exit 0; without "
                "--force such a fit is not written, exit 1)");
  addInputOptions(*cmd, a->input);
  return {cmd, [a] { return runFit2d(*a); }};
}

}  // namespace imucal::app
