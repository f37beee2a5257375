// Fuzzes the params-file reader (parseParams: app/offline/params_file.cpp, the file `imucal apply`
// and `calibrate --params` read, with the JSON guard of service/ and json_io's vec3/mat3 readers).
// Whatever the bytes, no crash, no exception, and a calibration that is read is usable: finite,
// A invertible (its smallest singular value > 0), radius > 0, gyro scales finite and non-zero.
#include "params_file.hpp"

#include <Eigen/SVD>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

void fail(const char* what) {
  std::fprintf(stderr, "fuzz_params_reader: a params file was read with %s\n", what);
  std::abort();
}

void require(const imucal::app::SensorParams& p) {
  const imucal::Calibration& c = p.cal;
  if (!c.A.allFinite() || !c.b.allFinite() || !c.b_std.allFinite() || !std::isfinite(c.radius)) fail("a non-finite value");
  if (!(c.radius > 0.0)) fail("a radius <= 0");
  const Eigen::JacobiSVD<imucal::Mat3> svd(c.A);
  const imucal::Vec3 sv = svd.singularValues();
  if (!(sv(2) > 0.0)) fail("a singular A");
}

}  // namespace

#ifdef IMUCAL_FUZZ_WITHOUT_ESTIMATOR
// scripts/fuzz links json_io.cpp without the estimator library (see fuzz_truth_reader.cpp).
const char* imucal::name(EllipsoidMethod /*m*/) { return "?"; }
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto f = imucal::app::parseParams(text, "fuzz");
  if (f) {
    if (f.value().accel) require(*f.value().accel);
    if (f.value().mag) require(*f.value().mag);
    if (const auto& g = f.value().gyro) {
      const imucal::Calibration& c = g->cal;
      if (!c.gyro_bias_dps.allFinite() || !c.gyro_scale.allFinite() || !c.gyro_temp_slope_dps_per_c.allFinite()) {
        fail("a non-finite gyro value");
      }
      if (c.gyro_scale.cwiseAbs().minCoeff() == 0.0) fail("a gyro scale of 0");
    }
  }
  return 0;
}
