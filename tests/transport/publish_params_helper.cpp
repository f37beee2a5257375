// Test helper: publishes imucal/params for --sensors sensors (ids p0..pK-1) x (accel, gyro, mag),
// every key twice (version 1, then version 2 with the values expectedParams() gives), prints
// "ready" and stays alive (the TRANSIENT_LOCAL history lives in the writer) until SIGTERM or
// --seconds. Usage: publish_params_helper DOMAIN SENSORS SECONDS
#include <imucal/transport/transport.hpp>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <thread>

#include "params_fixture.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
extern "C" void onTerm(int /*sig*/) { g_stop = 1; }
}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::cerr << "usage: publish_params_helper DOMAIN SENSORS SECONDS\n";
    return 2;
  }
  std::signal(SIGTERM, onTerm);
  const auto domain = static_cast<std::uint32_t>(std::atoi(argv[1]));
  const int sensors = std::atoi(argv[2]);
  const double seconds = std::atof(argv[3]);
  try {
    imucal::transport::Participant p(domain);
    imucal::transport::ParamsWriter w(p);
    for (std::uint32_t version = 1; version <= 2; ++version) {
      for (int i = 0; i < sensors; ++i) {
        for (imucal::Sensor k : {imucal::Sensor::accel, imucal::Sensor::gyro, imucal::Sensor::mag}) {
          w.write(imucal::test::expectedParams(i, k, version));
        }
      }
    }
    std::cout << "ready" << std::endl;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (g_stop == 0 && std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  } catch (const imucal::transport::Error& e) {
    std::cerr << "publish_params_helper: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
