// consumer_online FILE.csv [--mag-radius R]: runs imucal's online ellipsoid estimator over the
// accelerometer and the magnetometer of a sample file (imucal::hardware's CSV reader) and prints
// each calibration, corrected = A·(m − b), one value a line for scripts:
//   accel state calibrated
//   accel b 0.0123 -0.0045 0.0211        (sensor units: g, µT)
//   accel b_std 0.0011 0.0012 0.0010
//   accel A 1.01 0.002 ...               (row-major)
//   accel radius 1
// Exit 0 when the file was read, 1 when it could not be, 2 on bad usage.
#include <imucal/estimator/online_ellipsoid.hpp>
#include <imucal/hardware/sample_file.hpp>
#include <imucal/version.hpp>

#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <utility>

namespace {

void print(const char* kind, const imucal::OnlineEllipsoid& e) {
  const imucal::OnlineEstimate& est = e.estimate();
  std::printf("%s state %s\n", kind, imucal::name(est.state));
  std::printf("%s samples %.0f\n", kind, est.samples);
  std::printf("%s b %.9g %.9g %.9g\n", kind, est.cal.b.x(), est.cal.b.y(), est.cal.b.z());
  std::printf("%s b_std %.9g %.9g %.9g\n", kind, est.bias_std.x(), est.bias_std.y(), est.bias_std.z());
  std::printf("%s A", kind);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) std::printf(" %.9g", est.cal.A(r, c));
  }
  std::printf("\n%s radius %.9g\n", kind, est.cal.radius);
}

}  // namespace

int main(int argc, char** argv) {
  double mag_radius = 1.0;
  std::string path;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--mag-radius" && i + 1 < argc) {
      mag_radius = std::stod(argv[++i]);
    } else if (path.empty() && arg[0] != '-') {
      path = arg;
    } else {
      path.clear();
      break;
    }
  }
  if (path.empty()) {
    std::fprintf(stderr, "usage: consumer_online FILE.csv [--mag-radius R]   (imucal %s)\n",
                 imucal::kVersion);
    return 2;
  }

  auto opened = imucal::hw::SampleCsvReader::open(path, {});
  if (!opened) {
    std::fprintf(stderr, "consumer_online: %s\n", opened.error().message.c_str());
    return 1;
  }
  imucal::hw::SampleCsvReader reader = std::move(opened).value();
  imucal::OnlineEllipsoidOptions mag_options;
  mag_options.radius = mag_radius;
  auto accel_made = imucal::OnlineEllipsoid::create({});
  auto mag_made = imucal::OnlineEllipsoid::create(mag_options);
  if (!accel_made || !mag_made) {
    std::fprintf(stderr, "consumer_online: %s\n",
                 (!accel_made ? accel_made.error() : mag_made.error()).c_str());
    return 2;
  }
  imucal::OnlineEllipsoid accel = std::move(accel_made).value();
  imucal::OnlineEllipsoid mag = std::move(mag_made).value();
  bool have_accel = false;
  bool have_mag = false;
  std::int64_t n = 0;
  for (;;) {
    auto next = reader.next();
    if (!next) {
      std::fprintf(stderr, "consumer_online: %s line %zu: %s\n", path.c_str(), next.error().line,
                   next.error().message.c_str());
      return 1;
    }
    if (!next->has_value()) break;
    const imucal::Sample& s = **next;
    // The estimator wants increasing time stamps: a file without a t column gets 100 Hz.
    const std::int64_t t_ns = s.has(imucal::Channel::time) ? s.t_ns : n * 10'000'000;
    ++n;
    if (s.has(imucal::Channel::accel)) {
      have_accel = true;
      (void)accel.update(s.accel_g, t_ns);
    }
    if (s.has(imucal::Channel::mag)) {
      have_mag = true;
      (void)mag.update(s.mag_uT, t_ns);
    }
  }
  std::printf("samples %lld\n", static_cast<long long>(n));
  if (have_accel) {
    (void)accel.solve();  // the estimate of every sample read, not of the last solve interval
    print("accel", accel);
  }
  if (have_mag) {
    (void)mag.solve();
    print("mag", mag);
  }
  return 0;
}
