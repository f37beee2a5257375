// Fuzzes the truth-file reader (parseTruth: app/offline/json_io.cpp, with the JSON guard of
// service/ and the vec3/mat3 readers it shares with the params entries). Whatever the bytes, no
// crash, no exception, and a truth that is read holds finite numbers only. (The params file has
// its own target, fuzz_params_reader.cpp.)
#include "json_io.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

void requireFinite(const imucal::sim::SensorTruth& t) {
  if (!t.D.allFinite() || !t.b.allFinite() || !t.v_world.allFinite() || !std::isfinite(t.noise_sigma) ||
      t.noise_sigma < 0.0) {
    std::fprintf(stderr, "fuzz_truth_reader: a truth with a non-finite or negative value was read\n");
    std::abort();
  }
}

}  // namespace

#ifdef IMUCAL_FUZZ_WITHOUT_ESTIMATOR
// scripts/fuzz links json_io.cpp without the estimator library (compiling it with the sanitizers
// takes minutes); paramsEntry, which is not fuzzed, is the only user of this one function of it.
const char* imucal::name(EllipsoidMethod /*m*/) { return "?"; }
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto t = imucal::app::parseTruth(text, "fuzz");
  if (t) {
    if (t.value().accel) requireFinite(*t.value().accel);
    if (t.value().mag) requireFinite(*t.value().mag);
  }
  return 0;
}
