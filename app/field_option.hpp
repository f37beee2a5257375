#pragma once
// The local magnetic field on the command line, one parser for every command (issue 20):
//   --field VALUE         a magnitude with a unit: 47.8uT (or µT), 47835nT, 0.478G (gauss); a bare
//                         number is µT, but one that looks like nT (> 1000) or gauss (< 5) is
//                         refused with a hint naming the unit to add (the Earth's field is 22..67 µT);
//   --field-ned N,E,D     the field's north, east and down components (IGRF/WMM X, Y, Z), each with
//                         a unit or one unit after the last for all three (22825.7,5393.9,41690.9nT);
//   --location LAT,LON[,HEIGHT_KM] [--date YYYY-MM-DD|DECIMAL_YEAR]
//                         the World Magnetic Model's field there (geodetic WGS-84 degrees, height
//                         above the ellipsoid in km, default 0; date default today, UTC). Outside
//                         the model's validity (2025.0..2030.0) an error, or a warning with --force.
// Everything is returned in µT (imucal's magnetometer unit). imucal field (cmd_field.cpp) prints
// the model's values; the model is estimator/wmm.hpp and its file data/wmm/WMM2025.COF.
#include <imucal/estimator/result.hpp>
#include <imucal/estimator/types.hpp>
#include <imucal/estimator/wmm.hpp>

#include <CLI/CLI.hpp>

#include <iosfwd>
#include <optional>
#include <string>
#include <string_view>

namespace imucal::app {

/// A field value in µT from `text` (see above). `option` names the option in errors. With
/// `allow_negative` (a component) the sign is kept and the nT/gauss guess looks at |value|;
/// otherwise the value must be above 0. Errors: "--field 47835: a bare number is uT and 47835 uT
/// is 1000 times the Earth's field: if it is in nT, write 47835nT".
[[nodiscard]] Result<double, std::string> parseFieldValue(std::string_view text, std::string_view option,
                                                          bool allow_negative = false);

/// A CLI11 transform for a plain numeric option that takes a field value: it turns the text
/// (parseFieldValue) into the number of µT, or refuses it with parseFieldValue's error.
[[nodiscard]] CLI::Validator fieldValueTransform(const std::string& option);

/// North, east, down [µT] from "N,E,D" (see above); a bare triple is judged by its length.
[[nodiscard]] Result<Vec3, std::string> parseFieldNed(std::string_view text, std::string_view option);

/// A place on the WGS-84 ellipsoid.
struct GeodeticLocation {
  double latitude_deg = 0.0;   ///< geodetic latitude, −90..90 [deg], north positive
  double longitude_deg = 0.0;  ///< −180..180 [deg], east positive
  double height_km = 0.0;      ///< above the ellipsoid [km]
};

/// "LAT,LON[,HEIGHT_KM]": |lat| <= 90, |lon| <= 180, height −10..1000 km.
[[nodiscard]] Result<GeodeticLocation, std::string> parseLocation(std::string_view text,
                                                                  std::string_view option = "--location");

/// Today at 00:00 UTC as a decimal year (wmm.hpp's convention).
[[nodiscard]] double todayDecimalYear();

/// The WMM coefficient file: $IMUCAL_WMM_FILE if set, else the installed copy
/// (<prefix>/share/imucal/wmm/WMM2025.COF beside the executable's bin/, then the configured
/// install prefix's), else this source tree's data/wmm/WMM2025.COF. Errors list where it looked.
[[nodiscard]] Result<std::string, std::string> findWmmFile();

/// findWmmFile() read and parsed.
struct LoadedWmm {
  WmmModel model;
  std::string path;
};
[[nodiscard]] Result<LoadedWmm, std::string> loadWmm();

/// The model's field at a place and date.
struct FieldAtLocation {
  LoadedWmm wmm;
  GeodeticLocation location;
  double decimal_year = 0.0;
  bool within_validity = true;
  GeomagneticField field;

  [[nodiscard]] Vec3 nedMicrotesla() const;  ///< X, Y, Z [µT]
  /// "WMM-2025 at 36.9914, -122.0609, 0 km on 2026.970" (for notes and errors).
  [[nodiscard]] std::string describe() const;
};

/// Parses --location and --date (empty: today) and evaluates the model. Outside the model's
/// validity: an error naming it, or with `force` a warning written to `warnings`.
[[nodiscard]] Result<FieldAtLocation, std::string> fieldAtLocation(std::string_view location, std::string_view date,
                                                                   bool force, std::ostream& warnings);

/// The field options of a command and where it got them.
struct FieldOptions {
  std::string field;      ///< --field
  std::string field_ned;  ///< --field-ned
  std::string location;   ///< --location
  std::string date;       ///< --date
  CLI::App* cmd = nullptr;  ///< its --force flag (of the command, shared with other uses)
  bool own_force = false;

  [[nodiscard]] bool given() const { return !field.empty() || !field_ned.empty() || !location.empty(); }
  [[nodiscard]] bool forced() const;
};

/// Adds --field, --field-ned, --location, --date (and --force, unless the command has one: call it
/// after the command's other options). `what` says what the field is for, e.g. "the corrected
/// magnetometer vectors then have this length"; `default_text` what happens without them.
void addFieldOptions(CLI::App& cmd, FieldOptions& opt, const std::string& what,
                     const std::string& default_text, bool with_field = true);

/// The field the options give: its magnitude [µT], its NED vector when known, and a note saying
/// where it came from. nullopt when none was given. Errors are usage errors (exit 2).
struct ResolvedField {
  double magnitude_uT = 0.0;
  std::optional<Vec3> ned_uT;
  std::optional<FieldAtLocation> model;
  std::string note;  ///< e.g. "field 47.836 uT (WMM-2025 at 36.99, -122.06, 0 km on 2026.970)"
};
[[nodiscard]] Result<std::optional<ResolvedField>, std::string> resolveField(const FieldOptions& opt,
                                                                             std::ostream& warnings);

}  // namespace imucal::app
