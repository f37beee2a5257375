#pragma once
// The params that publish_params_helper publishes, for the tests that check what echo prints.
#include <imucal/transport/messages.hpp>

#include <string>

namespace imucal::test {

inline transport::ParamsMessage expectedParams(int sensor, Sensor kind, std::uint32_t version) {
  transport::ParamsMessage m;
  m.sensor_id = "p" + std::to_string(sensor);
  m.kind = kind;
  m.version = version;
  m.stamp_ns = 1'000'000'000LL * sensor + version;
  const double base = sensor + 0.1 * static_cast<int>(kind) + 0.01 * version;
  for (int i = 0; i < 9; ++i) m.cal.A(i / 3, i % 3) = base + i / 7.0;
  m.cal.b = Vec3(base, -base, base / 3.0);
  m.cal.radius = kind == Sensor::gyro ? 0.0 : 47.0 + base;
  m.cal.b_std = Vec3(0.1, 0.2, 0.3) * base;
  m.cal.gyro_bias_dps = Vec3(base, 2 * base, 3 * base);
  m.cal.gyro_scale = Vec3(1.01, 0.99, 1.0 + base / 1000.0);
  m.quality = {0.5 + base / 100.0, 0.01 * base, 1000.0 + base};
  return m;
}

}  // namespace imucal::test
