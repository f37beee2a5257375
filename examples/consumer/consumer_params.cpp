// consumer_params [--domain N] [--count N] [--timeout S]: subscribes to imucal/params with the
// C that idlc generated from the installed imucal.idl (share/imucal/idl/imucal.h, imucal.c) and
// the Cyclone DDS C API alone, prints the first N calibrations that arrive, one a line:
//   params imu0 accel v3 b 0.0123 -0.0045 0.0211 radius 1
// and exits 0, or 1 when fewer arrived within the timeout.
//
// The domain is created with the configuration CYCLONEDDS_URI names, which must be set: for a
// test, the loopback-only file file://<prefix>/share/imucal/examples/cyclonedds-loopback.xml.
// QoS as the service writes the topic (docs/dds.md): RELIABLE and TRANSIENT_LOCAL, so a late
// subscriber still gets every sensor's current calibration.
#include "imucal.h"

#include <dds/dds.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

const char* kindName(imucal_msg_SensorKind k) {
  switch (k) {
    case imucal_msg_SENSOR_ACCEL: return "accel";
    case imucal_msg_SENSOR_GYRO: return "gyro";
    case imucal_msg_SENSOR_MAG: return "mag";
  }
  return "?";
}

int fail(const char* what, dds_return_t rc) {
  std::fprintf(stderr, "consumer_params: %s: %s\n", what, dds_strretcode(rc));
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  dds_domainid_t domain = 0;
  int count = 1;
  double timeout_s = 30.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string arg = argv[i];
    if (arg == "--domain") {
      domain = static_cast<dds_domainid_t>(std::stoul(argv[i + 1]));
    } else if (arg == "--count") {
      count = std::stoi(argv[i + 1]);
    } else if (arg == "--timeout") {
      timeout_s = std::stod(argv[i + 1]);
    } else {
      std::fprintf(stderr, "consumer_params: unknown option %s\n", argv[i]);
      return 2;
    }
  }
  const char* uri = std::getenv("CYCLONEDDS_URI");
  if (uri == nullptr || *uri == '\0') {
    std::fprintf(stderr, "consumer_params: set CYCLONEDDS_URI to the Cyclone DDS configuration, e.g. "
                         "file://<prefix>/share/imucal/examples/cyclonedds-loopback.xml\n");
    return 2;
  }

  const dds_entity_t dom = dds_create_domain(domain, uri);
  if (dom < 0) return fail("creating the domain", dom);
  const dds_entity_t participant = dds_create_participant(domain, nullptr, nullptr);
  if (participant < 0) return fail("creating the participant", participant);
  const dds_entity_t topic =
      dds_create_topic(participant, &imucal_msg_Params_desc, "imucal/params", nullptr, nullptr);
  if (topic < 0) return fail("creating the topic", topic);
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, DDS_LENGTH_UNLIMITED);
  dds_qset_ownership(qos, DDS_OWNERSHIP_EXCLUSIVE);  // imucal/params is EXCLUSIVE (docs/dds.md): a SHARED endpoint does not match
  const dds_entity_t reader = dds_create_reader(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (reader < 0) return fail("creating the reader", reader);

  const dds_entity_t waitset = dds_create_waitset(participant);
  const dds_entity_t readable = dds_create_readcondition(reader, DDS_ANY_STATE);
  dds_waitset_attach(waitset, readable, reader);

  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  int received = 0;
  while (received < count) {
    const auto left = end - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds(0)) break;
    (void)dds_waitset_wait(waitset, nullptr, 0,
                           std::chrono::duration_cast<std::chrono::nanoseconds>(left).count());
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    dds_return_t n = 0;
    while (received < count && (n = dds_take(reader, samples, info, 1, 1)) > 0) {
      if (info[0].valid_data) {
        const auto* p = static_cast<const imucal_msg_Params*>(samples[0]);
        std::printf("params %s %s v%u b %.9g %.9g %.9g radius %.9g\n", p->sensor_id,
                    kindName(p->kind), p->version, p->cal.b[0], p->cal.b[1], p->cal.b[2],
                    p->cal.radius);
        ++received;
      }
      dds_return_loan(reader, samples, n);
      samples[0] = nullptr;
    }
    if (n < 0) {
      dds_delete(dom);
      return fail("taking a sample", n);
    }
  }
  std::fflush(stdout);
  dds_delete(dom);  // every entity of the domain with it
  if (received < count) {
    std::fprintf(stderr, "consumer_params: %d of %d params messages within %g s\n", received, count,
                 timeout_s);
    return 1;
  }
  return 0;
}
