// imucal field --location LAT,LON[,HEIGHT_KM] [--date YYYY-MM-DD|DECIMAL_YEAR] [--json] [--force]
// The Earth's main field of the World Magnetic Model 2025 (estimator/wmm.hpp) at a place and date.
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "commands.hpp"
#include "field_option.hpp"
#include "json_io.hpp"

namespace imucal::app {

namespace {

struct FieldArgs {
  std::string location;
  std::string date;
  bool json = false;
  bool force = false;
};

int runField(const FieldArgs& a) {
  // A missing or broken coefficient file is this installation's fault, not the command line's (exit 1).
  if (auto wmm = loadWmm(); !wmm) {
    std::cerr << "imucal field: " << wmm.error() << '\n';
    return kExitFailed;
  }
  std::ostringstream warnings;
  auto r = fieldAtLocation(a.location, a.date, a.force, warnings);
  std::cerr << warnings.str();
  if (!r) {
    std::cerr << "imucal field: " << r.error() << '\n';
    return kExitUsage;
  }
  const FieldAtLocation& f = r.value();
  const WmmModel& m = f.wmm.model;
  const GeomagneticField& g = f.field;
  if (a.json) {
    Json j{{"model", m.name},
           {"release_date", m.release_date},
           {"valid_from", m.validFrom()},
           {"valid_until", m.validUntil()},
           {"within_validity", f.within_validity},
           {"coefficients", f.wmm.path},
           {"decimal_year", f.decimal_year},
           {"latitude_deg", f.location.latitude_deg},
           {"longitude_deg", f.location.longitude_deg},
           {"height_km", f.location.height_km},
           {"x_nT", g.x_nT},
           {"y_nT", g.y_nT},
           {"z_nT", g.z_nT},
           {"h_nT", g.h_nT},
           {"f_nT", g.f_nT},
           {"inclination_deg", g.inclination_deg},
           {"declination_deg", g.declination_deg}};
    std::cout << dumpJson(j, 2) << '\n';
    return kExitOk;
  }
  std::printf("%s (released %s, valid %.1f to %.1f%s)\n", m.name.c_str(), m.release_date.c_str(), m.validFrom(),
              m.validUntil(), f.within_validity ? "" : "; this date is OUTSIDE it, extrapolated");
  std::printf("  at latitude %.6f deg, longitude %.6f deg, %.3f km above the WGS-84 ellipsoid\n",
              f.location.latitude_deg, f.location.longitude_deg, f.location.height_km);
  std::printf("  on %.4f (decimal year)\n", f.decimal_year);
  std::printf("  X (north)        %10.1f nT\n", g.x_nT);
  std::printf("  Y (east)         %10.1f nT\n", g.y_nT);
  std::printf("  Z (down)         %10.1f nT\n", g.z_nT);
  std::printf("  H (horizontal)   %10.1f nT\n", g.h_nT);
  std::printf("  F (total)        %10.1f nT\n", g.f_nT);
  std::printf("  I (inclination)  %10.2f deg (positive down)\n", g.inclination_deg);
  std::printf("  D (declination)  %10.2f deg (positive east of true north)\n", g.declination_deg);
  std::printf("  for the magnetometer: --field %.3fuT, or --field-ned %.1f,%.1f,%.1fnT\n", g.f_nT * 1e-3, g.x_nT,
              g.y_nT, g.z_nT);
  return kExitOk;
}

}  // namespace

Command addFieldCommand(CLI::App& root) {
  auto a = std::make_shared<FieldArgs>();
  CLI::App* cmd = root.add_subcommand(
      "field",
      "The Earth's main magnetic field at a place and date from the World Magnetic Model 2025 (NOAA "
      "NCEI/BGS, public domain; valid 2025.0 to 2030.0): X (north), Y (east), Z (down), H (horizontal), "
      "F (total) in nT, the inclination I and declination D in deg. The same model is behind --location "
      "of calibrate, two-point and run (docs/field.md)");
  cmd->add_option("--location", a->location,
                  "LAT,LON[,HEIGHT_KM]: geodetic latitude and longitude in deg (north and east positive, "
                  "|lat| <= 90, |lon| <= 180) and the height above the WGS-84 ellipsoid in km (default 0), "
                  "e.g. 36.9914,-122.0609,0.1")
      ->required();
  cmd->add_option("--date", a->date, "YYYY-MM-DD (00:00 UTC) or a decimal year such as 2027.5 (default today, UTC)");
  cmd->add_flag("--json", a->json, "Print the values as JSON (nT, deg, decimal year)");
  cmd->add_flag("--force", a->force,
                "Evaluate a date outside the model's validity (2025.0 to 2030.0) with a warning instead of "
                "an error (the secular variation is extrapolated)");
  cmd->footer(
      "The coefficient file: $IMUCAL_WMM_FILE, else <prefix>/share/imucal/wmm/WMM2025.COF, else the "
      "source tree's data/wmm/WMM2025.COF. Exit codes: 0 success, 1 the coefficient file missing or unreadable, 2 a bad location or "
      "date, or a date outside the model's validity without --force.");
  return {cmd, [a] { return runField(*a); }};
}

}  // namespace imucal::app
