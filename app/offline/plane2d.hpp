#pragma once
// The points of a 2D sensor (the lab's Part 3: a sensor turned in one plane) from a sample file,
// for `imucal fit2d` and the 2D section of `imucal report`, and the truth of
// `imucal simulate --case ellipse2d`.
//
// Which two columns are the plane's axes:
//  - `--columns x,y` (a headerless file) or a header `x,y`: generic axes, read as the plane's
//    two axes of the sensor (--plane, default xy; --sensor, default mag); `t`/`t_ms` and `_`
//    may stand beside them;
//  - `--columns mx,my` or a header naming exactly two axes of one sensor (mx,my; ax,az; ...):
//    those two are the plane (and the sensor);
//  - a sensor with all three axes: --plane picks two (default xy).
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "sample_input.hpp"

namespace imucal::app {

struct PlaneRequest {
  std::optional<std::string> sensor;  ///< accel | mag; unset: from the columns, else mag
  std::optional<std::string> plane;   ///< xy | xz | yz; unset: from the columns, else xy
};

struct PlanePoints {
  Sensor sensor = Sensor::mag;
  int axis0 = 0;  ///< 0 = x, 1 = y, 2 = z
  int axis1 = 1;
  bool generic = false;            ///< the file named its columns x, y (no sensor, no unit)
  std::string columns;             ///< the two columns read, e.g. "mx,my" or "x,y"
  std::vector<Vec2> p;             ///< [the sensor's unit, or the file's for generic columns]
  std::vector<double> t_s;         ///< per point: the time stamp, else the index / 50 Hz [s]
  bool has_time = false;

  [[nodiscard]] std::string plane() const;  ///< "xy", "xz" or "yz"
  [[nodiscard]] std::string unit() const;   ///< "uT", "g", or "" (generic)
};

/// Reads the plane's points (errors name the file, the columns and the option to use).
[[nodiscard]] Result<PlanePoints, std::string> loadPlanePoints(const std::string& path,
                                                               const InputOptions& input,
                                                               const PlaneRequest& request);

/// The header of a file holds exactly two axes of one sensor, or x,y, or a sensor whose third
/// axis reads 0 in every sample (imucal simulate --case ellipse2d writes mz = 0): a 2D file.
[[nodiscard]] bool isPlaneLog(const std::string& path, const InputOptions& input);

/// The truth of `imucal simulate --case ellipse2d --truth` (imucal.truth/1, key "ellipse2d"):
/// p = c + Rot(rotation)·(radius·a·cos φ, radius·b·sin φ) + noise, φ over the arc.
struct Ellipse2dTruthFile {
  double x0 = 0.0, y0 = 0.0;  ///< centre [unit]
  double a = 1.0, b = 1.0;    ///< scales: semi-axes a·radius, b·radius [1]
  double rotation_rad = 0.0;  ///< [rad]
  double radius = 1.0;        ///< R [unit]
  double noise_sigma = 0.0;   ///< per axis [unit]
  std::optional<double> arc_deg;  ///< arc covered [deg] (files before --arc: a full turn)
};
[[nodiscard]] Result<Ellipse2dTruthFile, std::string> readEllipse2dTruth(const std::string& path);

}  // namespace imucal::app
