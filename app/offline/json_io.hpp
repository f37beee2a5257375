#pragma once
// The params and truth files (JSON), and writing any file without ever leaving a half-written
// or bad one in place of a good one.
#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/statistics.hpp>
#include <imucal/hardware/sample_csv.hpp>
#include <imucal/simulation/tumble.hpp>

#include <filesystem>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace imucal::app {

using Json = nlohmann::ordered_json;

/// j as JSON text (indent < 0: one line) that never throws: a string that is not valid UTF-8 (a
/// sensor_id from DDS, a file name, a CSV cell) has its bad bytes replaced by U+FFFD, since JSON
/// text is UTF-8 (nlohmann's dump() would throw type_error 316 and abort the command). The text
/// is ASCII (\uXXXX beyond it): DEL and the C1 controls, which nlohmann writes raw otherwise,
/// would be escaped by the terminal-safe stdout (terminal_text.hpp) into something not JSON.
template <class BasicJson>
[[nodiscard]] std::string dumpJson(const BasicJson& j, int indent = -1) {
  return j.dump(indent, ' ', /*ensure_ascii=*/true, BasicJson::error_handler_t::replace);
}

[[nodiscard]] Json toJson(const Mat3& m);
[[nodiscard]] Json toJson(const Vec3& v);
[[nodiscard]] Result<Mat3, std::string> mat3FromJson(const Json& j, const std::string& where);
[[nodiscard]] Result<Vec3, std::string> vec3FromJson(const Json& j, const std::string& where);

/// n, mean, std, min, max of a norm (every JSON output and the params files' raw_norm).
[[nodiscard]] Json normStatsJson(const NormStats& s);

/// The head of a new imucal.params/1 document (format, writer, model, units), to which the
/// sensors' entries are added: calibrate --out and two-point --out (docs/formats.md).
[[nodiscard]] Json newParamsDocument();

/// One sensor's entry of an imucal.params/1 file.
[[nodiscard]] Json paramsEntry(const EllipsoidFit& fit, const hw::DropCounts& drops);

/// The truth of a simulation (imucal.truth/1): per sensor D, b, v_world, noise_sigma.
[[nodiscard]] Json truthJson(const sim::TumbleData& data, const sim::TumbleOptions& options);
struct SensorTruthFile {
  std::optional<sim::SensorTruth> accel;
  std::optional<sim::SensorTruth> mag;
};
/// Reads a truth file: at most 4 MiB (service::kMaxSmallJsonBytes) and 64 levels of nesting; any
/// problem (syntax, `1e999`, a wrong type, a missing or non-finite entry) is an error naming the
/// file and the field, never an exception.
[[nodiscard]] Result<SensorTruthFile, std::string> readTruth(const std::filesystem::path& path);
/// The same on the text of a truth file; the errors start with `where`.
[[nodiscard]] Result<SensorTruthFile, std::string> parseTruth(const std::string& text, const std::string& where);

/// Writes text to path through a temporary file in the same folder and a rename, so a reader
/// (or a crash) never sees a partial file and an existing file is replaced only by a complete one.
[[nodiscard]] Result<bool, std::string> writeFileAtomically(const std::filesystem::path& path,
                                                            const std::string& text);

/// Writes several files that belong together (samples and their truth) as writeFileAtomically
/// does, all or none: every text is written to its temporary file first, and only when all of
/// them are complete (and no path is a folder) are they renamed into place.
struct FileText {
  std::filesystem::path path;
  std::string text;
};
[[nodiscard]] Result<bool, std::string> writeFilesAtomically(const std::vector<FileText>& files);

/// A column of a CSV file imucal writes: its name (as in the header line) and its unit ("" for
/// text columns, "1" for dimensionless numbers).
struct CsvColumn {
  std::string name;
  std::string unit;
};
/// The columns of a sample CSV that hw::SampleCsvWriter writes for these channels, with their
/// units: t s, accel g, gyro deg/s, mag uT, temp C, or raw counts (raw = true; t stays in s).
[[nodiscard]] std::vector<CsvColumn> sampleCsvColumns(std::uint8_t channels, bool raw);

/// Every CSV imucal writes is one header line of column names and then data rows only, so that
/// pandas.read_csv, numpy.genfromtxt(names=True), csv.DictReader and MATLAB's readtable load it
/// as it is. What the file is (the command that wrote it, the units, notes) is in its sidecar
/// FILE.meta.json (imucal.csv-meta/1), written with it by writeFilesAtomically (docs/report.md,
/// "CSV files for other tools").
[[nodiscard]] std::filesystem::path csvMetaPath(const std::filesystem::path& csv);
/// The sidecar of csv: {format, file (its name), written_by, columns [{name, unit}], notes}.
[[nodiscard]] FileText csvMetaFile(const std::filesystem::path& csv, const std::string& written_by,
                                   const std::vector<CsvColumn>& columns, const std::string& notes);

/// A command's file option: its name for messages ("--out", "FILE") and its value ("" = unset).
struct NamedPath {
  std::string option;
  std::string path;
};
/// Why the outputs cannot be written as given: an output that names the same file as an input or
/// as another output (which would overwrite a recording, or one result with the other). Empty
/// when they are all distinct; unset paths are skipped.
[[nodiscard]] std::string outputClash(const std::vector<NamedPath>& inputs, const std::vector<NamedPath>& outputs);

/// Why an output file cannot be written, checked before the work (without creating anything):
/// its folder does not exist, is not a folder or is not writable, or the path is a folder.
/// "--out: folder /nonexistent does not exist". Empty when every set path looks writable.
[[nodiscard]] std::string checkOutputWritable(const std::vector<NamedPath>& outputs);

}  // namespace imucal::app
