// ros_ref_listener: a ROS 2 subscriber as rmw_cyclonedds makes one, built from the reference
// transcription of the ROS types (../shared/ros2/ros2_msgs.idl) and nothing of imucal. It reads
// sensor_msgs/Imu and sensor_msgs/MagneticField on the DDS topics given (BEST_EFFORT, VOLATILE,
// XCDR1 only: the sensor-data profile) and prints, one JSON object a line on stdout:
//   {"event":"ready"}                                 its readers exist
//   {"event":"matched","topic":..,"type_name":..,"reliability":"best_effort"|"reliable",
//    "durability":..,"data_representation":[ids]}   the first writer matched by each reader
//   {"event":"sample","topic":"imu"|"mag",..,"cdr":"hex"}  every sample (the first Imu taken raw with
//                                                     dds_takecdr: "cdr" holds its bytes, header included)
//   {"event":"end","imu":N,"mag":M}
// until each topic given has --count samples or --timeout seconds have passed.
//
//   ros_ref_listener --domain D [--imu TOPIC] [--mag TOPIC] [--count N] [--timeout S]
#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "ros2_msgs.h"

namespace {

void die(const char* what, dds_return_t rc) {
  std::fprintf(stderr, "ros_ref_listener: %s: %s\n", what, dds_strretcode(rc));
  std::exit(2);
}

dds_entity_t check(dds_entity_t e, const char* what) {
  if (e < 0) die(what, e);
  return e;
}

std::string json(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      o += b;
    } else {
      o += c;
    }
  }
  return o + "\"";
}

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string arr(const double* v, int n) {
  std::string o = "[";
  for (int i = 0; i < n; ++i) o += (i ? "," : "") + num(v[i]);
  return o + "]";
}

std::string vec3(double x, double y, double z) {
  const double v[3] = {x, y, z};
  return arr(v, 3);
}

std::string header(const std_msgs_msg_dds__Header_& h) {
  return "\"sec\":" + std::to_string(h.stamp.sec) + ",\"nanosec\":" + std::to_string(h.stamp.nanosec) +
         ",\"frame_id\":" + json(h.frame_id != nullptr ? h.frame_id : "");
}

std::string imuLine(const sensor_msgs_msg_dds__Imu_& m, const std::string& cdr) {
  std::string o = "{\"event\":\"sample\",\"topic\":\"imu\"," + header(m.header);
  o += ",\"orientation\":" +
       arr(std::vector<double>{m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w}.data(), 4);
  o += ",\"orientation_covariance\":" + arr(m.orientation_covariance, 9);
  o += ",\"angular_velocity\":" + vec3(m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z);
  o += ",\"angular_velocity_covariance\":" + arr(m.angular_velocity_covariance, 9);
  o += ",\"linear_acceleration\":" + vec3(m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z);
  o += ",\"linear_acceleration_covariance\":" + arr(m.linear_acceleration_covariance, 9);
  if (!cdr.empty()) o += ",\"cdr\":\"" + cdr + "\"";
  return o + "}";
}

std::string magLine(const sensor_msgs_msg_dds__MagneticField_& m) {
  std::string o = "{\"event\":\"sample\",\"topic\":\"mag\"," + header(m.header);
  o += ",\"magnetic_field\":" + vec3(m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z);
  o += ",\"magnetic_field_covariance\":" + arr(m.magnetic_field_covariance, 9);
  return o + "}";
}

/// The first matched writer's topic, type and QoS as a JSON line (empty: none matched yet).
std::string matchedLine(dds_entity_t reader) {
  dds_instance_handle_t ih[4];
  const dds_return_t n = dds_get_matched_publications(reader, ih, 4);
  if (n <= 0) return "";
  dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, ih[0]);
  if (ep == nullptr) return "";
  std::string o = "{\"event\":\"matched\",\"topic\":" + json(ep->topic_name) + ",\"type_name\":" + json(ep->type_name);
  dds_reliability_kind_t rel{};
  dds_duration_t blocking = 0;
  if (dds_qget_reliability(ep->qos, &rel, &blocking)) {
    o += ",\"reliability\":\"" + std::string(rel == DDS_RELIABILITY_RELIABLE ? "reliable" : "best_effort") + "\"";
  }
  dds_durability_kind_t dur{};
  if (dds_qget_durability(ep->qos, &dur)) {
    o += ",\"durability\":\"" + std::string(dur == DDS_DURABILITY_VOLATILE ? "volatile" : "not_volatile") + "\"";
  }
  uint32_t nrep = 0;
  dds_data_representation_id_t* reps = nullptr;
  o += ",\"data_representation\":[";
  if (dds_qget_data_representation(ep->qos, &nrep, &reps)) {
    for (uint32_t i = 0; i < nrep; ++i) o += (i ? "," : "") + std::to_string(reps[i]);
    dds_free(reps);
  }
  o += "]}";
  dds_builtintopic_free_endpoint(ep);
  return o;
}

void emit(const std::string& line) {
  std::fputs(line.c_str(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  int domain = -1;
  std::string imu_topic, mag_topic;
  long count = 50;
  double timeout_s = 30.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const char* v = argv[i + 1];
    if (k == "--domain") domain = std::atoi(v);
    else if (k == "--imu") imu_topic = v;
    else if (k == "--mag") mag_topic = v;
    else if (k == "--count") count = std::atol(v);
    else if (k == "--timeout") timeout_s = std::atof(v);
    else {
      std::fprintf(stderr, "ros_ref_listener: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  if (domain < 0 || (imu_topic.empty() && mag_topic.empty())) {
    std::fprintf(stderr, "usage: ros_ref_listener --domain D [--imu TOPIC] [--mag TOPIC] [--count N] [--timeout S]\n");
    return 2;
  }
  std::ifstream xf(IMUCAL_LOOPBACK_XML_FILE);
  std::stringstream xs;
  xs << xf.rdbuf();
  const std::string xml = xs.str();
  if (xml.empty()) {
    std::fprintf(stderr, "ros_ref_listener: cannot read %s\n", IMUCAL_LOOPBACK_XML_FILE);
    return 2;
  }
  const dds_entity_t dom = dds_create_domain(static_cast<dds_domainid_t>(domain), xml.c_str());
  if (dom < 0) die("dds_create_domain", dom);
  const dds_entity_t pp = check(dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr),
                                "dds_create_participant");
  // The sensor-data profile (SensorDataQoS), XCDR1 only, as rmw_cyclonedds subscribes. A deep
  // history so that nothing is overwritten before this process takes it.
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1000);
  const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(q, 1, &xcdr1);
  dds_entity_t imu_reader = 0, mag_reader = 0;
  if (!imu_topic.empty()) {
    const dds_entity_t t = check(dds_create_topic(pp, &sensor_msgs_msg_dds__Imu__desc, imu_topic.c_str(), nullptr, nullptr),
                                 "creating the Imu topic");
    imu_reader = check(dds_create_reader(pp, t, q, nullptr), "creating the Imu reader");
  }
  if (!mag_topic.empty()) {
    const dds_entity_t t = check(
        dds_create_topic(pp, &sensor_msgs_msg_dds__MagneticField__desc, mag_topic.c_str(), nullptr, nullptr),
        "creating the MagneticField topic");
    mag_reader = check(dds_create_reader(pp, t, q, nullptr), "creating the MagneticField reader");
  }
  dds_delete_qos(q);
  const dds_entity_t ws = check(dds_create_waitset(pp), "dds_create_waitset");
  for (dds_entity_t r : {imu_reader, mag_reader}) {
    if (r == 0) continue;
    check(dds_waitset_attach(ws, check(dds_create_readcondition(r, DDS_ANY_STATE), "readcondition"), r), "attach");
  }
  emit("{\"event\":\"ready\"}");

  long n_imu = 0, n_mag = 0;
  bool imu_matched = false, mag_matched = false, raw_done = false;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  const auto done = [&] {
    return (imu_reader == 0 || n_imu >= count) && (mag_reader == 0 || n_mag >= count);
  };
  while (!done() && std::chrono::steady_clock::now() < end) {
    (void)dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(50));
    if (imu_reader != 0 && !imu_matched) {
      const std::string m = matchedLine(imu_reader);
      if (!m.empty()) {
        emit(m);
        imu_matched = true;
      }
    }
    if (mag_reader != 0 && !mag_matched) {
      const std::string m = matchedLine(mag_reader);
      if (!m.empty()) {
        emit(m);
        mag_matched = true;
      }
    }
    if (imu_reader != 0) {
      if (!raw_done) {
        // One sample as the bytes on the wire (its serdata), then decoded from those bytes.
        ddsi_serdata* sd = nullptr;
        dds_sample_info_t si{};
        const dds_return_t n = dds_takecdr(imu_reader, &sd, 1, &si, DDS_ANY_STATE);
        if (n < 0) die("dds_takecdr", n);
        if (n == 1 && si.valid_data) {
          const uint32_t size = ddsi_serdata_size(sd);
          std::vector<unsigned char> bytes(size);
          ddsi_serdata_to_ser(sd, 0, size, bytes.data());
          std::string hex;
          char b[4];
          for (unsigned char c : bytes) {
            std::snprintf(b, sizeof b, "%02x", c);
            hex += b;
          }
          sensor_msgs_msg_dds__Imu_ m{};
          if (!ddsi_serdata_to_sample(sd, &m, nullptr, nullptr)) {
            std::fprintf(stderr, "ros_ref_listener: cannot decode the raw Imu sample\n");
            return 2;
          }
          emit(imuLine(m, hex));
          dds_sample_free(&m, &sensor_msgs_msg_dds__Imu__desc, DDS_FREE_CONTENTS);
          ++n_imu;
          raw_done = true;
        }
        if (n == 1) ddsi_serdata_unref(sd);
      }
      void* ptrs[64] = {nullptr};
      dds_sample_info_t infos[64];
      const dds_return_t n = dds_take(imu_reader, ptrs, infos, 64, 64);
      if (n < 0) die("dds_take (Imu)", n);
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        emit(imuLine(*static_cast<sensor_msgs_msg_dds__Imu_*>(ptrs[i]), ""));
        ++n_imu;
      }
      if (n > 0) dds_return_loan(imu_reader, ptrs, n);
    }
    if (mag_reader != 0) {
      void* ptrs[64] = {nullptr};
      dds_sample_info_t infos[64];
      const dds_return_t n = dds_take(mag_reader, ptrs, infos, 64, 64);
      if (n < 0) die("dds_take (MagneticField)", n);
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        emit(magLine(*static_cast<sensor_msgs_msg_dds__MagneticField_*>(ptrs[i])));
        ++n_mag;
      }
      if (n > 0) dds_return_loan(mag_reader, ptrs, n);
    }
  }
  emit("{\"event\":\"end\",\"imu\":" + std::to_string(n_imu) + ",\"mag\":" + std::to_string(n_mag) + "}");
  dds_delete(dom);
  return 0;
}
