#pragma once
// Figures of calibrations applied to data they were not fitted on (issue 20): the validation set
// (--validate or --split) corrected with every method's training calibration, and the given
// calibrations (--params) on the training data. Each is a pair of figures: the norm before and
// after over the samples, and the histograms of the norms with the normal of the same mean and std.
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/types.hpp>

#include <optional>
#include <span>
#include <string>
#include <vector>

#include "calibrate.hpp"
#include "plot.hpp"

namespace imucal::app::report {

/// One calibration to draw: its key entry, the calibration and a colour ("#rrggbb").
struct DrawnCalibration {
  std::string label;
  EllipsoidCalibration cal;
  std::string colour;
};

/// The two figures (NAME = prefix + tag + "_norm_" / "_hist_" + sensor) of the vectors m corrected
/// by each calibration; `what` names the data in the titles ("validation data").
[[nodiscard]] std::vector<Figure> correctedNormFigures(const std::string& prefix, const std::string& tag,
                                                       const std::string& what, const SensorReport& rep,
                                                       std::span<const Vec3> m,
                                                       const std::vector<DrawnCalibration>& cals,
                                                       std::size_t max_points);

/// The validation set with the training calibration of every method that succeeded and of every
/// given calibration (tag "valid").
[[nodiscard]] std::vector<Figure> validationFigures(const std::string& prefix, const SensorReport& rep,
                                                    std::span<const Vec3> valid, std::size_t max_points);

/// The given calibrations (--params) on the training data, with the saved method's calibration
/// for comparison (tag "params"); empty when the sensor has none.
[[nodiscard]] std::vector<Figure> givenFigures(const std::string& prefix, const CalibrationReport& report,
                                               const SensorReport& rep, std::span<const Vec3> train,
                                               std::size_t max_points);

struct ReportOptions;
struct Section;

/// report's samples section: --split (train on the first fraction of the log, validate on the
/// rest) and --params (the given calibrations into cs.given). Empty, or the error.
[[nodiscard]] std::string validationSetup(const ReportOptions& o, std::span<const Sample>& train,
                                          std::optional<std::span<const Sample>>& valid, CalibrateSettings& cs);
/// Adds the validation figures (with --validate or --split) and the given calibrations' figures
/// (with --params) of one sensor to the section.
void addValidationFigures(Section& sec, const std::string& prefix, const CalibrationReport& report,
                          const SensorReport& rep, std::span<const Sample> train,
                          std::optional<std::span<const Sample>> valid, std::size_t max_points);

}  // namespace imucal::app::report
