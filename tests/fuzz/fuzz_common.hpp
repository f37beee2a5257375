#pragma once
// Shared by the fuzz targets: layouts chosen by the first input byte, and the one property every
// target checks: whatever the bytes, a sample that comes out is finite (no NaN or Inf ever
// reaches an estimator). A violation aborts, which libFuzzer and the replay driver report.
#include <imucal/hardware/units.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace imucal::fuzz {

inline void requireFinite(const Sample& s, const char* where) {
  const bool ok = s.accel_g.allFinite() && s.gyro_dps.allFinite() && s.mag_uT.allFinite() &&
                  std::isfinite(s.temp_c);
  if (!ok) {
    std::fprintf(stderr, "%s: non-finite sample value\n", where);
    std::abort();
  }
}

/// A column layout and scale from one selector byte (so the fuzzer explores all of them).
struct Layout {
  std::vector<std::string> columns;
  hw::ScaleOptions scale;
};

inline Layout layoutFor(unsigned char selector) {
  static const std::vector<std::vector<std::string>> kLayouts = {
      {"ax", "ay", "az"},
      {"mx", "my", "mz"},
      {"ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz"},
      {"t", "ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz", "temp"},
      {"gx", "gy", "gz", "t_ms"},
      {"ax", "ay", "az", "_", "mx", "my", "mz"},
      {"ax"},
  };
  Layout l;
  l.columns = kLayouts[selector % kLayouts.size()];
  const unsigned scale = (selector / kLayouts.size()) % 4U;
  if (scale == 1) l.scale.units = hw::Units::raw;
  if (scale == 2) l.scale = *hw::devicePreset("bno055");
  if (scale == 3) {
    l.scale.units = hw::Units::raw;
    l.scale.mag_bits = 14;
    l.scale.accel_range_g = 16;
  }
  return l;
}

}  // namespace imucal::fuzz
