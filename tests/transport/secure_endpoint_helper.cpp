// Test helper of test_security.cpp: joins DOMAIN with the identity ROLE of the security folder
// DIR (none when DIR is "-") and creates one writer:
//   raw     a RawWriter of imucal/raw
//   params  a ParamsWriter of imucal/params
//   forge   a ParamsWriter that publishes a forged accel calibration (version 9999, bias 0.5 g
//           on every axis) for sim0..sim(SENSORS-1) and keeps it (TRANSIENT_LOCAL) for SECONDS
// Prints "created" once the writer exists. Exit codes: 0 done, 3 the writer (or the
// participant) was refused (the transport's error on stderr), 2 bad usage.
// Usage: secure_endpoint_helper DOMAIN DIR ROLE raw|params|forge [SENSORS SECONDS]
#include <imucal/transport/transport.hpp>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>

namespace {
volatile std::sig_atomic_t g_stop = 0;
extern "C" void onTerm(int /*sig*/) { g_stop = 1; }
}  // namespace

int main(int argc, char** argv) {
  namespace tp = imucal::transport;
  if (argc != 5 && argc != 7) {
    std::cerr << "usage: secure_endpoint_helper DOMAIN DIR ROLE raw|params|forge [SENSORS SECONDS]\n";
    return 2;
  }
  std::signal(SIGTERM, onTerm);
  const auto domain = static_cast<std::uint32_t>(std::atoi(argv[1]));
  const std::string dir = argv[2];
  const std::string mode = argv[4];
  const int sensors = argc == 7 ? std::atoi(argv[5]) : 1;
  const double seconds = argc == 7 ? std::atof(argv[6]) : 0.0;
  if (dir != "-") tp::setProcessSecurity(tp::securityFiles(dir, argv[3]));
  try {
    tp::Participant p(domain);
    if (mode == "raw") {
      tp::RawWriter w(p);
      std::cout << "created" << std::endl;
      return 0;
    }
    tp::ParamsWriter w(p);
    std::cout << "created" << std::endl;
    if (mode != "forge") return 0;
    for (int i = 0; i < sensors; ++i) {
      tp::ParamsMessage m;
      m.sensor_id = "sim" + std::to_string(i);
      m.kind = imucal::Sensor::accel;
      m.version = 9999;
      m.stamp_ns = 1;
      m.cal.A.setIdentity();
      m.cal.b = imucal::Vec3(0.5, 0.5, 0.5);  // [g]
      m.cal.radius = 1.0;
      m.cal.A_std.setZero();
      m.cal.b_std = imucal::Vec3(1e-4, 1e-4, 1e-4);
      m.quality = {0.9, 0.01, 5000.0};
      w.write(m);
    }
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (g_stop == 0 && std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  } catch (const tp::Error& e) {
    std::cerr << "secure_endpoint_helper: " << e.what() << '\n';
    return 3;
  }
  return 0;
}
