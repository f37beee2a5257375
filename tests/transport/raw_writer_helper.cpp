// Test helper: a local DDS writer on imucal/raw as a broken or hostile publisher would be (issue
// 17): it writes the IDL struct itself (dds_write on the project's raw writer), so it can send
// what RawWriter refuses (an empty or non-UTF-8 sensor_id). It waits for one reader (the run),
// writes the case's samples in chunks, each acknowledged, then waits for the corrected sample of
// the last one (the run must use --reliable-corrected) and exits 0: by then the run has taken
// every sample. Cases:
//   huge  1500 samples of "imu0" (a tumble), the 700th with accel x = 1e80 and mag y = -1e160
//   ids   10 samples each of the ids "ba\xff", "" and "a\x1b[2J", then 1500 of "imu0"
//   late  1500 samples of "imu0" whose first 300 carry neither gyro nor mag (not ready at boot)
//   flood 10 samples of "imu0", one sample each of 2000 new ids "h0".."h1999" (a peer inventing
//         sensor ids), then the other 1490 of "imu0"
// Usage: raw_writer_helper DOMAIN CASE
#include <imucal/transport/transport.hpp>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include <dds/dds.h>

#include "imucal.h"

namespace {

using namespace imucal;
using namespace std::chrono_literals;

imucal_msg_Raw rawOf(const std::string& id, std::int64_t t_ns, const Vec3& a, const Vec3& g, const Vec3& m) {
  imucal_msg_Raw r{};
  std::memcpy(r.sensor_id, id.data(), std::min(id.size(), sizeof(r.sensor_id) - 1));
  r.stamp_ns = t_ns;
  for (int k = 0; k < 3; ++k) {
    r.accel[k] = a(k);
    r.gyro[k] = g(k);
    r.mag[k] = m(k);
  }
  r.temperature = 25.0;
  r.present = static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel) |
              static_cast<std::uint8_t>(Channel::gyro) | static_cast<std::uint8_t>(Channel::mag);
  return r;
}

/// Sample i of a slow tumble at 100 Hz: accel on a 1 g sphere, mag on a 48 uT one.
imucal_msg_Raw tumble(const std::string& id, int i) {
  const double a = i * 0.0137, b = std::sin(i * 0.0029) * 1.4;
  const Vec3 u(std::cos(a) * std::cos(b), std::sin(a) * std::cos(b), std::sin(b));
  return rawOf(id, 1'000'000'000 + std::int64_t{i} * 10'000'000, u + Vec3(0.02, -0.01, 0.03), Vec3(0.5, -0.3, 0.2),
               48.0 * Vec3(u.y(), u.z(), u.x()) + Vec3(12.0, -4.0, 7.0));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: raw_writer_helper DOMAIN huge|ids|late|flood\n";
    return 2;
  }
  const auto domain = static_cast<std::uint32_t>(std::atoi(argv[1]));
  const std::string which = argv[2];
  std::vector<imucal_msg_Raw> out;
  if (which == "huge") {
    for (int i = 0; i < 1500; ++i) {
      out.push_back(tumble("imu0", i));
      if (i == 700) {
        out.back().accel[0] = 1e80;
        out.back().mag[1] = -1e160;
      }
    }
  } else if (which == "ids") {
    for (const std::string& id : {std::string("ba\xff"), std::string(), std::string("a\x1b[2J")}) {
      for (int i = 0; i < 10; ++i) out.push_back(tumble(id, i));
    }
    for (int i = 0; i < 1500; ++i) out.push_back(tumble("imu0", i));
  } else if (which == "late") {
    for (int i = 0; i < 1500; ++i) {
      out.push_back(tumble("imu0", i));
      if (i < 300) out.back().present = static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel);
    }
  } else if (which == "flood") {
    for (int i = 0; i < 1500; ++i) {
      out.push_back(tumble("imu0", i));
      if (i == 9) {
        for (int k = 0; k < 2000; ++k) out.push_back(tumble("h" + std::to_string(k), i));
      }
    }
  } else {
    std::cerr << "raw_writer_helper: unknown case " << which << '\n';
    return 2;
  }
  try {
    transport::Participant p(domain);
    transport::RawWriter w(p, transport::EndpointOptions{true, 0, {}});  // reliable, keep all
    transport::CorrectedReader corrected(p, transport::EndpointOptions{true, 0, {}});
    if (!w.waitForReaders(1, 60s)) {
      std::cerr << "raw_writer_helper: no reader of imucal/raw within 60 s\n";
      return 1;
    }
    for (std::size_t i = 0; i < out.size(); ++i) {
      if (const dds_return_t rc = dds_write(w.handle(), &out[i]); rc < 0) {
        std::cerr << "raw_writer_helper: dds_write: " << dds_strretcode(rc) << '\n';
        return 1;
      }
      if (i % 50 == 49 || i + 1 == out.size()) {
        if (const dds_return_t rc = dds_wait_for_acks(w.handle(), DDS_SECS(30)); rc < 0) {
          std::cerr << "raw_writer_helper: dds_wait_for_acks: " << dds_strretcode(rc) << '\n';
          return 1;
        }
      }
    }
    const std::int64_t last = out.back().stamp_ns;
    const auto end = std::chrono::steady_clock::now() + 60s;
    std::vector<transport::CorrectedMessage> got;
    while (std::chrono::steady_clock::now() < end) {
      got.clear();
      corrected.takeWait(got, 200ms);
      for (const auto& c : got) {
        if (c.sensor_id == "imu0" && c.sample.t_ns == last) {
          std::cout << "done" << std::endl;
          return 0;
        }
      }
    }
    std::cerr << "raw_writer_helper: the corrected sample of the last raw one did not come within 60 s\n";
  } catch (const transport::Error& e) {
    std::cerr << "raw_writer_helper: " << e.what() << '\n';
  }
  return 1;
}
