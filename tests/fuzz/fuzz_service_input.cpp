// libFuzzer target: the DDS input path of the service. Raw samples built from the input bytes
// (sensor id bytes, stamp, present bits, values including huge, NaN, infinite and denormal ones)
// go through Service::update as runDdsLoop gives them (the id as Traits<RawMessage>::fromIdl
// makes it: the bytes of the IDL's char[64] up to the first NUL, so 0..64 bytes; the sample
// fields as they are), with bursts of plausible samples (a rigid tumble: accel, mag and gyro of
// one motion, turning and holding still) so
// the estimators solve and accept and the bad samples meet calibrated sensors too. The fuzzer
// feeds Service::update directly: the IDL struct needs Cyclone's generated types, and fromIdl is
// a copy of the fields. At the end the property of issue 17: saveState -> encodeState ->
// decodeState succeeds and a new Service restore()s it; any failure aborts.
//
// Input: byte 0 picks the options (a small sensor cap, a small full scale, the idle times); then
// records, each a kind byte and its payload (see below), until the bytes end.
#include <imucal/service/service.hpp>
#include <imucal/service/state_file.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>

namespace {

using namespace imucal;

class Bytes {
 public:
  Bytes(const std::uint8_t* d, std::size_t n) : d_(d), n_(n) {}
  [[nodiscard]] bool empty() const { return i_ >= n_; }
  std::uint8_t u8() { return i_ < n_ ? d_[i_++] : 0; }
  template <class T>
  T raw() {
    T v{};
    unsigned char b[sizeof(T)] = {};
    for (auto& c : b) c = u8();
    std::memcpy(&v, b, sizeof(T));
    return v;
  }

 private:
  const std::uint8_t* d_;
  std::size_t n_;
  std::size_t i_ = 0;
};

/// A value: raw bytes as a double, one of the values that break arithmetic, or a plausible one.
double value(Bytes& in) {
  static const double kSpecial[] = {std::numeric_limits<double>::quiet_NaN(),
                                    std::numeric_limits<double>::infinity(),
                                    -std::numeric_limits<double>::infinity(),
                                    1e80,
                                    -1e160,
                                    std::numeric_limits<double>::max(),
                                    std::numeric_limits<double>::denorm_min(),
                                    -4.9e-320,
                                    -0.0,
                                    16.000001,
                                    2000.5,
                                    4899.99,
                                    1e10};
  const std::uint8_t sel = in.u8();
  if (sel < 16) return in.raw<double>();
  if (sel < 48) return kSpecial[sel % (sizeof(kSpecial) / sizeof(kSpecial[0]))];
  return (static_cast<double>(sel) - 152.0) / 100.0 * (1.0 + in.u8() / 64.0);  // about ±1..5
}

/// last + d, or last when that overflows (the target's own arithmetic is defined too).
std::int64_t plus(std::int64_t last, std::int64_t d) {
  std::int64_t t = 0;
  return __builtin_add_overflow(last, d, &t) ? last : t;
}

std::int64_t stamp(Bytes& in, std::int64_t last) {
  const std::uint8_t sel = in.u8();
  switch (sel % 8) {
    case 0: return in.raw<std::int64_t>();
    case 1: return std::numeric_limits<std::int64_t>::max() - in.u8();
    case 2: return std::numeric_limits<std::int64_t>::min() + in.u8();
    case 3: return plus(last, -static_cast<std::int64_t>(in.u8()) * 1'000'000);  // backwards
    case 4: return (std::int64_t{1} << 62) + in.u8() - 128;                      // the service's bound
    default: return plus(last, 10'000'000);                                        // 100 Hz
  }
}

/// The id as the DDS reader gives it: char[64] up to the first NUL (64 bytes when none).
std::string idOf(Bytes& in) {
  const std::uint8_t len = in.u8();
  char buf[64] = {};
  const std::size_t n = len % 66;  // 0..65: also beyond the buffer
  for (std::size_t k = 0; k < n; ++k) {
    const char c = static_cast<char>(in.u8());
    if (k < sizeof(buf)) buf[k] = c;
  }
  if (len >= 200) return "imu" + std::to_string(len % 4);  // a few good ids, often repeated
  return {buf, strnlen(buf, sizeof(buf))};
}

[[noreturn]] void failWith(const char* what, const std::string& why) {
  std::fprintf(stderr, "fuzz_service_input: %s: %s\n", what, why.c_str());
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  Bytes in(data, size);
  const std::uint8_t opt = in.u8();
  std::int64_t clock_ns = 0;
  service::ServiceOptions o;
  if ((opt & 0x01) != 0) o.max_sensors = 1 + (opt >> 4U) % 4;
  if ((opt & 0x02) != 0) o.full_scale = {2.0, 250.0, 100.0};
  if ((opt & 0x04) != 0) o.idle_calibrated_s = 60.0;
  if ((opt & 0x08) != 0) o.save_min_samples = 0;
  o.status_period_s = 0.05;
  o.clock_ns = [&clock_ns] { return clock_ns; };
  service::NullSink sink;
  service::Service svc(o, sink);
  std::string id = "imu0";
  std::int64_t t = 0;
  std::size_t samples = 0;
  constexpr std::size_t kMaxSamples = 20000;  // an input: ~0.1 s built with g++ -O2, ~1 s under the sanitizers
  std::uint32_t phase = 0;
  while (!in.empty() && samples < kMaxSamples) {
    const std::uint8_t kind = in.u8();
    clock_ns += static_cast<std::int64_t>(kind >> 5U) * 50'000'000'000;  // 0..350 s: idle expiry
    switch (kind % 4) {
      case 0: {  // a new id for what follows
        id = idOf(in);
        break;
      }
      case 1: {  // one sample from the bytes
        Sample s;
        s.t_ns = stamp(in, t);
        s.present = in.u8();
        for (int k = 0; k < 3; ++k) s.accel_g(k) = value(in);
        for (int k = 0; k < 3; ++k) s.gyro_dps(k) = value(in);
        for (int k = 0; k < 3; ++k) s.mag_uT(k) = value(in);
        s.temp_c = value(in);
        svc.update(id, s, 0, (kind & 0x10) != 0);
        t = s.t_ns;
        ++samples;
        break;
      }
      default: {  // a burst of a rigid tumble: accel and mag of one attitude, the gyro its rate
        const std::size_t n = 50 * (1 + static_cast<std::size_t>(in.u8() % 40));
        const double bias = (in.u8() - 128.0) / 512.0;
        const std::uint8_t present = (kind % 4) == 2 ? 0x0F : 0x03;
        constexpr double kRateZ = 1.37, kRateX = 0.291;  // [rad/s] about world x, then body z
        const Vec3 g(0.0, 0.0, 1.0), m(20.0, 0.0, -43.0);  // [g], [uT] in the world frame
        for (std::size_t k = 0; k < n && samples < kMaxSamples; ++k, ++samples, ++phase) {
          // 0.5 s turning, 1 s still (the accelerometer's ellipsoid takes still samples).
          const bool turning = phase % 150 < 50;
          const double steps = (phase / 150) * 50.0 + std::min<double>(phase % 150, 50);
          const double a = steps * kRateZ * 0.01, b = steps * kRateX * 0.01;  // 100 Hz
          const Mat3 Rz = Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix();
          const Mat3 R = Eigen::AngleAxisd(b, Vec3::UnitX()).toRotationMatrix() * Rz;  // body to world
          const Vec3 w_body = Rz.transpose() * Vec3(kRateX, 0.0, 0.0) + Vec3(0.0, 0.0, kRateZ);  // [rad/s]
          Sample s;
          if (t > std::numeric_limits<std::int64_t>::max() - 10'000'000) t = 0;
          t += 10'000'000;
          s.t_ns = t;
          s.present = present;
          s.accel_g = 1.02 * (R.transpose() * g) + Vec3::Constant(bias);
          s.gyro_dps = (turning ? w_body : Vec3::Zero()) * (180.0 / 3.14159265358979323846) + Vec3(0.3, -0.2, 0.1);
          s.mag_uT = R.transpose() * m + Vec3(10.0, -5.0, 3.0 + bias);
          svc.update(id, s);
        }
        break;
      }
    }
  }
  svc.finish();
  const service::ServiceState saved = svc.saveState();
  auto encoded = service::encodeState(saved);
  if (!encoded) failWith("the saved state does not encode", encoded.error());
  const std::string text = std::move(encoded).value();
  auto decoded = service::decodeState(text, "fuzz.json");
  if (!decoded) failWith("the saved state does not decode", decoded.error());
  service::NullSink sink2;
  service::Service again(o, sink2);
  if (auto why = again.restore(decoded.value())) failWith("the saved state does not restore", *why);
  if (again.sensors() != saved.sensors.size()) failWith("restore", "a sensor was lost");
  return 0;
}
