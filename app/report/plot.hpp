#pragma once
// Figures of a report: the data of each plot as a CSV table, a gnuplot script that draws it into
// a PNG and an SVG, and gnuplot run as a child process on that script.
//
// A figure is written as NAME.csv (or NAME_PART.csv for several tables), NAME.gp, NAME.png and
// NAME.svg in one folder; the script refers to the tables by their file names, so a user can
// rerun `gnuplot NAME.gp` there, or load the CSV into MATLAB, Octave or Python.
#include <imucal/estimator/result.hpp>

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace imucal::app::report {

/// A table of numbers with named columns (column-major). Non-finite values are written as empty
/// fields, which gnuplot treats as missing and spreadsheet readers as NaN.
class Table {
 public:
  Table() = default;
  explicit Table(std::vector<std::string> names);
  /// Appends a column; every column must end up with the same length.
  void addColumn(std::string name, std::vector<double> values);
  [[nodiscard]] std::size_t rows() const { return cols_.empty() ? 0 : cols_.front().size(); }
  [[nodiscard]] std::size_t columns() const { return names_.size(); }
  [[nodiscard]] const std::vector<std::string>& names() const { return names_; }
  /// 1-based index of a column for a gnuplot `using` clause; throws std::out_of_range if absent.
  [[nodiscard]] std::size_t col(const std::string& name) const;
  /// One row; its size must equal the number of columns.
  void addRow(const std::vector<double>& row);
  /// CSV text: a header line of the column names, one line per row, and nothing else (no `#`
  /// line: pandas, numpy.genfromtxt(names=True), csv.DictReader and readtable load it as it is).
  [[nodiscard]] std::string csv() const;

 private:
  std::vector<std::string> names_;
  std::vector<std::vector<double>> cols_;
};

/// One curve, drawn from a table of the figure: `plot 'FILE' skip 1 using USING with STYLE title`.
struct Curve {
  std::size_t table = 0;  ///< index into Figure::tables
  std::string using_;     ///< gnuplot using clause, e.g. "1:2" or "1:($3-$4):($3+$4)"
  std::string style;      ///< gnuplot `with` clause, e.g. "lines lw 1.5 lc rgb '#1f77b4'"
  std::string title;      ///< key entry; empty = notitle
};

/// A function curve (no data), e.g. a slope line or a unit circle in parametric form.
struct FunctionCurve {
  std::string expression;  ///< e.g. "1e-2/sqrt(x)"
  std::string style;
  std::string title;
};

struct Panel {
  std::string title;
  std::string xlabel;
  std::string ylabel;
  bool logx = false;
  bool logy = false;
  bool equal_axes = false;       ///< `set size ratio -1` (point clouds)
  bool parametric = false;       ///< functions are given as "x(t), y(t)" with t in [0, 2π]
  std::vector<std::string> set;  ///< extra gnuplot commands before the plot (labels, objects)
  std::vector<Curve> curves;
  std::vector<FunctionCurve> functions;
};

struct Figure {
  std::string name;   ///< file stem: NAME.png, NAME.svg, NAME.gp, NAME.csv
  std::string title;  ///< shown above the panels, and in the HTML page
  std::string caption;  ///< a sentence for the HTML page: what the figure shows
  int width = 900;    ///< [pixels] of the PNG (the SVG has the same size)
  int height = 600;
  int rows = 1;       ///< panel layout
  int cols = 1;
  std::vector<Panel> panels;
  /// The data; table k is written as NAME.csv when there is one, else NAME_PART.csv.
  std::vector<Table> tables;
  std::vector<std::string> table_parts;  ///< the PART of each table's file name
  std::vector<std::string> table_comments;  ///< per table: what it is, its units (written as `#` lines of NAME.gp)

  /// Adds a table and returns its index.
  std::size_t addTable(Table t, std::string part, std::string comment);
  /// The file name of table k.
  [[nodiscard]] std::string tableFile(std::size_t k) const;
};

// --- helpers for the look of a figure (issue 20, item 8) -------------------------------------
// Every panel starts with its key (legend) below the plot area (kKeyBelow), so that it never sits
// on the data; a panel that wants it elsewhere pushes kKeyOutsideRight (or "unset key") into
// Panel::set. A scatter of a long log draws at most kMaxScatterPoints points (thinningStride),
// faint (faintColour), over a running median and 5-95 % band (runningBand) that summarise all
// the samples.

/// The key below the plot area, in rows (each panel's default).
inline constexpr const char* kKeyBelow = "set key below horizontal center";
/// The key right of the plot area, one entry a line (for many entries or narrow panels).
inline constexpr const char* kKeyOutsideRight = "set key outside right top vertical";
/// The most points a scatter of one series draws; longer series are thinned.
inline constexpr std::size_t kMaxScatterPoints = 4000;

/// Every k-th index so that at most max of n rows remain (1: all of them; max = 0: no limit).
[[nodiscard]] std::size_t thinningStride(std::size_t n, std::size_t max);

/// A gnuplot colour spec `lc rgb '#AARRGGBB'` of rgb ("#RRGGBB") with the given transparency (0
/// opaque .. 1 invisible): for points drawn under a summary line.
[[nodiscard]] std::string faintColour(const std::string& rgb, double transparency);

/// Quantiles of y in consecutive windows of about n / windows samples: per window the mean of t,
/// and the lo, 0.5 and hi quantiles of the finite y (NaN when a window has none).
struct Band {
  std::vector<double> t;
  std::vector<double> lo;
  std::vector<double> median;
  std::vector<double> hi;
};
[[nodiscard]] Band runningBand(const std::vector<double>& t, const std::vector<double>& y, std::size_t windows,
                               double lo_q = 0.05, double hi_q = 0.95);

/// Fixes the left and right margins of every panel of a multiplot (screen fractions), so that the
/// x axes of panels stacked in one column line up whatever their keys and tick labels; with
/// kKeyOutsideRight the key sits in the right margin. For a one-column layout.
void alignPanels(Figure& fig, double left = 0.09, double right = 0.80);

/// The gnuplot to run and the terminals it has.
struct Gnuplot {
  std::string program;        ///< absolute path of the executable
  std::string png_terminal;   ///< "pngcairo" or, without cairo, "png"
};

/// Finds gnuplot (program: a name searched on PATH, or a path) and which PNG terminal it has.
/// Errors: not found, not executable, or neither pngcairo nor png available.
[[nodiscard]] Result<Gnuplot, std::string> findGnuplot(const std::string& program);

/// The gnuplot script of a figure that writes NAME.png and NAME.svg into the current folder.
[[nodiscard]] std::string gnuplotScript(const Figure& fig, const std::string& png_terminal);

/// Writes the CSV tables and the script of a figure into dir and runs gnuplot there. Errors carry
/// the figure's name and gnuplot's messages; warnings gnuplot printed are appended to warnings.
[[nodiscard]] Result<bool, std::string> renderFigure(const Figure& fig,
                                                     const std::filesystem::path& dir,
                                                     const Gnuplot& gnuplot,
                                                     std::string& warnings);

/// Quotes a string for a gnuplot script (single quotes; embedded quotes doubled).
[[nodiscard]] std::string gpQuote(const std::string& s);

/// Writes text to path (created or truncated); an error names the file and the system's reason
/// ("cannot write DIR/x.csv: No space left on device").
[[nodiscard]] Result<bool, std::string> writeTextFile(const std::filesystem::path& path, const std::string& text);

/// " (the file system of DIR is full)" when it has no block left for this user, else empty: said
/// after a failure of gnuplot, whose own message on a full disk is often none.
[[nodiscard]] std::string fullDiskHint(const std::filesystem::path& dir);

}  // namespace imucal::app::report
