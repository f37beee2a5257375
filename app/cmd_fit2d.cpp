// imucal fit2d FILE --radius R : the lab's 2D ellipse calibration.
#include <imucal/estimator/ellipse2d.hpp>
#include <imucal/estimator/units.hpp>

#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "input.hpp"

namespace imucal::app {

namespace {

struct Fit2dArgs {
  std::string file;
  double radius = 1.0;
  std::string sensor = "mag";
  std::string plane = "xy";
  InputOptions input;
};

void printNorms(const char* label, const NormStats& s) {
  std::printf("  %-22s mean %12.6f   std %12.6f   min %12.6f   max %12.6f\n", label, s.mean, s.std,
              s.min, s.max);
}

int runFit2d(const Fit2dArgs& a) {
  auto log = loadSamples(a.file, a.input);
  if (!log) {
    std::cerr << "imucal fit2d: " << log.error() << '\n';
    return kExitFailed;
  }
  const Sensor sensor = a.sensor == "accel" ? Sensor::accel : Sensor::mag;
  const int i0 = a.plane[0] - 'x';
  const int i1 = a.plane[1] - 'x';
  std::vector<Vec2> p;
  for (const Sample& s : log.value().samples) {
    if (s.has(channelOf(sensor))) p.emplace_back(s.vec(sensor)(i0), s.vec(sensor)(i1));
  }
  if (p.empty()) {
    std::cerr << "imucal fit2d: " << a.file << " has no " << name(sensor) << " samples\n";
    return kExitFailed;
  }
  const std::string u = unit(sensor);
  std::printf("%s, %s plane, %zu points, radius R = %g\n", name(sensor), a.plane.c_str(), p.size(),
              a.radius);
  int rc = kExitOk;
  auto axis = fitAxisAlignedEllipse(p, a.radius);
  if (!axis) {
    std::cerr << "imucal fit2d: two-step least squares failed: " << axis.error().message << '\n';
    rc = kExitFailed;
  } else {
    const AxisAlignedEllipseFit& f = axis.value();
    std::printf(
        "two-step least squares, (x-x0)^2/a^2 + (y-y0)^2/b^2 = R^2:\n"
        "  x0 = %.6f %s   y0 = %.6f %s   a = %.6f   b = %.6f   (semi-axes %.6f, %.6f %s)\n",
        f.centre(0), u.c_str(), f.centre(1), u.c_str(), f.a, f.b, f.semiAxes()(0), f.semiAxes()(1),
        u.c_str());
    const NormComparison2d n = compareNorms(p, f.calibration());
    printNorms(("before [" + u + "]").c_str(), n.before);
    printNorms("after [R units]", n.after);
  }
  auto conic = fitConicEllipse(p, a.radius);
  if (!conic) {
    std::cerr << "imucal fit2d: general conic fit failed: " << conic.error().message << '\n';
    rc = kExitFailed;
  } else {
    const ConicEllipseFit& f = conic.value();
    std::printf(
        "general conic (rotated ellipse, cross-coupling):\n"
        "  centre = (%.6f, %.6f) %s   semi-axes = (%.6f, %.6f) %s   angle = %.4f deg\n"
        "  corrected = A2 (p - centre), A2 = [[%.6g, %.6g], [%.6g, %.6g]]\n",
        f.centre(0), f.centre(1), u.c_str(), f.semi_axes(0), f.semi_axes(1), u.c_str(),
        f.angle * kRadToDeg, f.A2(0, 0), f.A2(0, 1), f.A2(1, 0), f.A2(1, 1));
    const NormComparison2d n = compareNorms(p, f.calibration());
    printNorms("after [R units]", n.after);
  }
  return rc;
}

}  // namespace

Command addFit2dCommand(CLI::App& root) {
  auto a = std::make_shared<Fit2dArgs>();
  CLI::App* cmd = root.add_subcommand(
      "fit2d",
      "2D ellipse calibration of two axes of a sensor (e.g. a compass turned in the horizontal "
      "plane): the two-step least squares with R known, and a general conic fit for a rotated "
      "ellipse; prints the parameters and the norm mean/std before and after");
  cmd->add_option("FILE", a->file, "Sample file (CSV)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--radius", a->radius,
                  "R: the length the corrected 2D vectors should have (e.g. the horizontal field "
                  "in uT, or 1; 1e-9..1e9)")
      ->required()
      ->check(finitePositive() & finiteRange(1e-9, 1e9));
  cmd->add_option("--sensor", a->sensor, "accel or mag")
      ->check(CLI::IsMember({"accel", "mag"}))
      ->capture_default_str();
  cmd->add_option("--plane", a->plane, "The two axes: xy, xz or yz")
      ->check(CLI::IsMember({"xy", "xz", "yz"}))
      ->capture_default_str();
  addInputOptions(*cmd, a->input);
  return {cmd, [a] { return runFit2d(*a); }};
}

}  // namespace imucal::app
