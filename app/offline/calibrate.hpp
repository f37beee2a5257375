#pragma once
// The offline calibration job: fit every requested sensor with every requested method, and
// compare the methods on training and validation data (the lab's table), and against the truth
// of a simulation when it is known.
#include "json_io.hpp"

#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/online_pipeline.hpp>
#include <imucal/estimator/statistics.hpp>

#include <iosfwd>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace imucal::app {

/// Every method of kEllipsoidMethods, in its order.
[[nodiscard]] inline std::vector<EllipsoidMethod> allEllipsoidMethods() {
  std::vector<EllipsoidMethod> all;
  for (const EllipsoidMethodInfo& info : kEllipsoidMethods) all.push_back(info.method);
  return all;
}

/// A calibration given to the job (calibrate --params P.json): compared as a row of the table on
/// the same training and validation data as the methods, never refitted.
struct GivenCalibration {
  std::string label;          ///< where it comes from, e.g. "P.json (lab)"
  Sensor sensor = Sensor::accel;
  EllipsoidCalibration cal;   ///< corrected = A (m - b), |corrected| ~ cal.radius
};

struct ParamsFile;  // params_file.hpp
/// The accel and mag calibrations of a params file as given rows, labelled "FILE (method)".
[[nodiscard]] std::vector<GivenCalibration> givenCalibrations(const ParamsFile& params, const std::string& path);

struct CalibrateSettings {
  std::vector<Sensor> sensors{Sensor::accel, Sensor::mag};
  std::vector<EllipsoidMethod> methods = allEllipsoidMethods();  ///< default: every method
  int lab_iterations = 20;
  double naive_percentile = 1.0;   ///< [%]
  std::optional<double> field_uT;  ///< magnetometer radius [µT]; 1 (field units) when absent
  double rate_hz = 50.0;           ///< online: sample rate of logs without a time column [Hz]
  double forgetting_time_s = 0.0;  ///< online: forgetting time constant [s]; 0 = none
  std::ostream* trace = nullptr;   ///< online: where to write the trace CSV
  std::size_t trace_every = 50;    ///< online: samples between trace rows
  std::vector<GivenCalibration> given;  ///< rows of given calibrations (--params)
};

/// The outcome of one method on one sensor (docs: README, "calibrate --method all").
///   ok:      a calibration.
///   refused: the method ran and declined to give one, by its own criterion on these data: the
///            online estimator did not reach `calibrated` (its coverage or uncertainty gates), or a
///            batch fit found too few samples, samples in a plane, too small a coverage of the
///            ellipsoid (parameters not determined) or data that an ellipsoid does not describe.
///   failed:  an error: a non-finite input, invalid options, an iteration that did not converge.
enum class MethodStatus : std::uint8_t { ok, refused, failed };
[[nodiscard]] const char* name(MethodStatus s);
/// How a batch fit's error counts (refused or failed, as above).
[[nodiscard]] MethodStatus statusOf(FitError::Code c);

struct MethodResult {
  EllipsoidMethod method = EllipsoidMethod::mle;
  MethodStatus status = MethodStatus::ok;
  std::optional<EllipsoidFit> fit;  ///< present exactly when status is ok
  std::string error;                ///< why it was refused or failed
  NormStats train;                  ///< corrected norms on the training data [radius unit]
  std::optional<NormStats> valid;   ///< and on the validation data
  std::optional<double> bias_error;    ///< |b − b_true| [sensor unit]
  std::optional<double> matrix_error;  ///< rotation-free ‖S − I‖_F
  /// Coverage of the training directions [0, 1] (coverage.hpp: naive, lab and mle from
  /// EllipsoidFit::coverage, online its estimator's own), and the faces it lacks in words.
  std::optional<double> coverage;
  std::string coverage_missing;
  /// naive and lab: why the data do not determine this fit (EllipsoidFit::warning); empty when
  /// they do. A weak fit is reported (the lab's numbers on every file) but --out needs --force.
  std::string warning;
  /// With truth, the lab's Part 7 check Adist·Atilde − I, Adist = |v_true|·D_true (the sensor's
  /// response to a unit vector: the lab's data scaled to ±1 of the vector's length), so that the
  /// ideal is 0 whatever the unit; and the same with the fit turned by the rotation R the tumble
  /// cannot see (Atilde·Adist = R·S, S symmetric: Adist·Rᵀ·Atilde − I), which is 0 up to noise.
  std::optional<Mat3> part7_check;
  std::optional<Mat3> part7_aligned;
  /// online: said with the result, e.g. that it is the last accepted calibration because the
  /// estimator restarted after it ("accepted at t = …; the estimator restarted at t = … (cause)
  /// and has not been accepted since"); empty otherwise.
  std::string note;
};

/// online: what an ellipsoid estimator went through over the log (runCalibration's observer).
struct OnlineHistory {
  std::vector<RestartEvent> restarts;  ///< every restart, in order (t_ns: the sample's stamp)
  std::optional<EllipsoidFit> accepted;  ///< the last estimate that was `calibrated` at a solve
  std::int64_t accepted_t_ns = 0;        ///< the stamp of the sample of that solve [ns]
  std::uint64_t seen_revision = 0;       ///< OnlineEllipsoid::revision() at the last sample
  std::uint64_t seen_restarts = 0;       ///< counters().restarts at the last sample
};

/// A given calibration on this job's data (CalibrateSettings::given). Its corrected norms are
/// rescaled to the job's radius (× radius / cal.radius) when its radius differs, so the row
/// compares with the methods' (a params file in field units against --field 47.8, say).
struct GivenResult {
  GivenCalibration given;
  double scale = 1.0;       ///< radius / given.cal.radius applied to its corrected norms
  NormStats train;
  std::optional<NormStats> valid;
  std::optional<double> coverage;  ///< of the training directions by this calibration [0, 1]
  std::string coverage_missing;
  std::optional<double> bias_error;
  std::optional<double> matrix_error;
  /// The calibration as used for the norms: A × scale, so |corrected| ~ the job's radius.
  [[nodiscard]] EllipsoidCalibration scaled() const {
    return {given.cal.A * scale, given.cal.b, given.cal.radius * scale};
  }
};

struct SensorReport {
  Sensor sensor = Sensor::accel;
  double radius = 1.0;              ///< reference magnitude of the corrected vectors
  std::string radius_unit;          ///< "g", "uT" or "field units"
  /// The length of the measured vector in the file's unit when known (the truth's |v|, else the
  /// field given in uT): the lab scales the data by it to ±1 before its fit, so its Atilde is
  /// this one times it (`--show-matrices`, "Atilde_lab" in the JSON).
  std::optional<double> lab_scale;
  NormStats raw_train;              ///< raw norms [sensor unit]
  std::optional<NormStats> raw_valid;
  std::vector<MethodResult> methods;
  std::vector<GivenResult> given;       ///< the given calibrations of this sensor, in order
  std::optional<OnlineHistory> online;  ///< when online ran on this sensor
};

struct GyroReport {
  /// The filter's estimate, its bias that of the raw gyro at the temperature model's T0 (with a
  /// model: the filter's bias plus the model's offset, calibrationOf(estimate, model)).
  GyroEstimate estimate;
  std::optional<GyroTemperatureEstimate> temperature;  ///< the model, once it has a measurement
  GyroTemperatureCounters temperature_counters;
  GyroFilterCounters counters;
  GyroVerdict verdict;  ///< the service's accept gate: only a calibrated gyro goes to a params file
};

struct CalibrationReport {
  std::vector<SensorReport> sensors;
  std::optional<GyroReport> gyro;  ///< online, when the samples carry a gyro
  [[nodiscard]] bool allSucceeded() const;
  /// The method whose fit --out saves: mle when it was run (--method all), else the first one run.
  [[nodiscard]] static EllipsoidMethod savedMethod(const std::vector<EllipsoidMethod>& methods);
  /// The saved method succeeded on every sensor: the job succeeded (exit 0, --out is written),
  /// whatever the other methods did.
  [[nodiscard]] bool savedSucceeded(const std::vector<EllipsoidMethod>& methods) const;
  /// "sensor method: warning" of every saved fit that is weak (has a warning); empty when none is.
  [[nodiscard]] std::vector<std::string> savedWarnings(const std::vector<EllipsoidMethod>& methods) const;
  /// The fit to save for a sensor: mle when it was run and succeeded, else the first success
  /// (--out writes only when savedSucceeded()).
  [[nodiscard]] const EllipsoidFit* chosen(Sensor s) const;
};

/// Vectors of one sensor, from the samples that carry it.
[[nodiscard]] std::vector<Vec3> vectorsOf(std::span<const Sample> samples, Sensor s);

/// --split F (0 < F < 1): the first round(F·N) samples of `train` train, the rest become `valid`
/// (a later part of the same log, not interleaved samples). An error, with nothing changed, when
/// either part would hold fewer than 2 samples. Shared by calibrate and report.
[[nodiscard]] std::string splitTrainValid(double fraction, std::span<const Sample>& train,
                                          std::optional<std::span<const Sample>>& valid);

/// --params P.json...: the accel and mag calibrations of every file, appended to settings.given;
/// the first file that cannot be read is the error. Shared by calibrate and report.
[[nodiscard]] std::string addGivenCalibrations(const std::vector<std::string>& paths, CalibrateSettings& settings);

[[nodiscard]] CalibrationReport runCalibration(std::span<const Sample> train,
                                               std::optional<std::span<const Sample>> valid,
                                               const SensorTruthFile* truth,
                                               const CalibrateSettings& settings);

/// The restarts of the online estimators, in words: per sensor the count, the first
/// kListedRestarts with time, cause and reason, then how many more (empty without restarts).
inline constexpr std::size_t kListedRestarts = 5;
void printRestarts(std::ostream& out, const CalibrationReport& report);

/// The lab's table: per sensor and method, norm mean and std on training and validation data,
/// and with truth the parameter errors.
/// With show_matrices, Atilde and Btilde of every fit (the lab's form) under its row.
void printTable(std::ostream& out, const CalibrationReport& report, bool show_matrices = false);

/// The lab's Part 7 check (MethodResult::part7_check): Adist·Atilde − I with Adist = magnitude·D;
/// aligned: with Atilde turned first by the rotation the tumble cannot see.
[[nodiscard]] Mat3 part7Check(const Mat3& atilde, const Mat3& D_true, double magnitude, bool aligned);

[[nodiscard]] Json reportJson(const CalibrationReport& report);

/// An imucal.params/1 document with the chosen fit of every sensor.
[[nodiscard]] Json paramsJson(const CalibrationReport& report, const hw::DropCounts& drops);

}  // namespace imucal::app
