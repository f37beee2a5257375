// Test helper: a local DDS writer built from idl/imucal.idl with the Cyclone C API alone, as an
// attacker on the same host would build it (no imucal::transport, which refuses bad ids): it
// publishes one imucal/params message (accel, version 1) whose sensor_id is the bytes given in
// hex (any bytes but NUL), prints "ready" and stays alive (the TRANSIENT_LOCAL history lives in
// the writer) until SIGTERM or SECONDS. The participant takes CYCLONEDDS_URI (the tests set the
// repository's loopback configuration). Usage: raw_params_writer DOMAIN HEX_ID SECONDS
#include <dds/dds.h>

#include "imucal.h"

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

namespace {
volatile std::sig_atomic_t g_stop = 0;
extern "C" void onTerm(int /*sig*/) { g_stop = 1; }

int fail(const char* what, dds_return_t rc) {
  std::fprintf(stderr, "raw_params_writer: %s: %s\n", what, dds_strretcode(rc));
  return 1;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: raw_params_writer DOMAIN HEX_ID SECONDS\n");
    return 2;
  }
  std::signal(SIGTERM, onTerm);
  const auto domain = static_cast<dds_domainid_t>(std::atoi(argv[1]));
  const std::string hex = argv[2];
  const double seconds = std::atof(argv[3]);
  imucal_msg_Params m{};
  if (hex.empty() || hex.size() % 2 != 0 || hex.size() / 2 >= sizeof m.sensor_id) {
    std::fprintf(stderr, "raw_params_writer: HEX_ID must be 1..63 bytes in hex\n");
    return 2;
  }
  for (std::size_t i = 0; i < hex.size() / 2; ++i) {
    m.sensor_id[i] = static_cast<char>(std::strtoul(hex.substr(2 * i, 2).c_str(), nullptr, 16));
  }
  m.kind = imucal_msg_SENSOR_ACCEL;
  m.version = 1;
  m.stamp_ns = 1'000'000'000;
  for (int i = 0; i < 9; i += 4) m.cal.A[i] = 1.0;  // identity
  m.cal.radius = 1.0;
  m.quality.coverage = 1.0;
  m.quality.samples = 1000.0;

  const dds_entity_t participant = dds_create_participant(domain, nullptr, nullptr);
  if (participant < 0) return fail("dds_create_participant", participant);
  const dds_entity_t topic = dds_create_topic(participant, &imucal_msg_Params_desc, "imucal/params", nullptr, nullptr);
  if (topic < 0) return fail("dds_create_topic", topic);
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_ownership(qos, DDS_OWNERSHIP_EXCLUSIVE);  // imucal/params is EXCLUSIVE (docs/dds.md): a SHARED endpoint does not match
  const dds_entity_t writer = dds_create_writer(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (writer < 0) return fail("dds_create_writer", writer);
  if (const dds_return_t rc = dds_write(writer, &m); rc < 0) return fail("dds_write", rc);
  std::printf("ready\n");
  std::fflush(stdout);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (g_stop == 0 && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  dds_delete(participant);
  return 0;
}
