#pragma once
// The content of a report: for each input file a section with its tables and figures.
//  - samples (a tumble log): the lab's table (norm mean and std per method, training and
//    validation), per sensor the norm before and after calibration over time, histograms of the
//    norms with fitted normals, the lab method's parameters over its iterations, the online
//    estimate over time with its ±2σ band and the sphere coverage, and the point clouds before
//    and after in three projections with the unit circle; the online gyro estimate when the log
//    has a gyro;
//  - trace (from `imucal calibrate --method online --trace`): the online figures from the trace;
//  - gyro (a stationary gyro log): rate and bias over time, integrated drift, Allan deviation
//    with its −1/2 and +1/2 slopes; with --angle (a rotation log) the scale factor per rotation.
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <imucal/estimator/statistics.hpp>

#include "sample_input.hpp"
#include "html.hpp"
#include "plot.hpp"

namespace imucal::app::report {

struct ReportOptions {
  std::string kind = "auto";   ///< auto | samples | trace | gyro | 2d
  std::string sensor = "all";  ///< accel | mag | all
  InputOptions input;
  std::string validate;        ///< samples: validation file
  std::optional<double> split;  ///< samples: the first fraction trains, the rest validates
  std::vector<std::string> params;  ///< samples: given calibrations (imucal.params/1) to draw
  std::string truth;           ///< samples: truth of a simulation (imucal.truth/1)
  int lab_iterations = 20;
  std::optional<double> field_uT;
  std::optional<double> rate_hz;  ///< sample rate of a log without a time column [Hz]
  double forgetting_s = 0.0;
  // gyro logs
  std::optional<double> duration_s;
  double skip_s = 0.0;
  std::optional<double> window_s;     ///< drift: moving-mean window [s]; default from the length
  std::optional<double> reference_s;  ///< drift: reference period [s]; default min(10, length/2)
  std::vector<double> angles_deg;     ///< rotation log: the known angle(s) [deg]
  std::optional<double> min_static_s;
  std::size_t max_points = 20000;     ///< rows of a plotted time series (every k-th sample beyond)
  std::optional<double> radius;       ///< 2d: R, the length of the corrected vectors (default 1)
};

/// A part of a section's page: HTML, or a figure (by index into Section::figures).
struct Block {
  std::string html;
  int figure = -1;
};

struct Section {
  std::string heading;
  std::string kind;  ///< samples, trace or gyro
  std::vector<Figure> figures;
  std::vector<Block> blocks;
  std::vector<std::pair<std::string, std::string>> files;  ///< extra files: name, content
  std::vector<std::pair<std::string, std::string>> file_labels;  ///< name, what it is

  HtmlBuilder& html() { return current_; }
  void addFigure(Figure f);
  void addFile(std::string name, std::string content, std::string label);
  /// Moves the pending HTML into the blocks (call before reading blocks).
  void flush();

 private:
  HtmlBuilder current_;
};

/// The columns of a histogram figure: per bin of h, the count of x in it and the count a normal of
/// x's mean and std would put there.
void histColumns(std::span<const double> x, const imucal::Histogram& h, std::vector<double>& count,
                 std::vector<double>& normal);

/// The section of one input; prefix starts every file name it writes.
[[nodiscard]] Result<Section, std::string> buildSection(const std::string& path,
                                                        const std::string& prefix,
                                                        const ReportOptions& options);

}  // namespace imucal::app::report
