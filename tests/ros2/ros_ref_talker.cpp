// Test peer: a ROS 2 IMU driver as ROS would put it on DDS, built from the reference IDL
// (../shared/ros2/ros2_msgs.idl) and the Cyclone C API alone. It publishes sensor_msgs Imu_ and
// MagneticField_ on rt/IMU_TOPIC and rt/MAG_TOPIC (BEST_EFFORT, KEEP_LAST 5, VOLATILE, XCDR1: the
// sensor-data profile) from a text file, one message a line, in the file's order:
//
//   imu SEC NANOSEC FRAME_ID AX AY AZ GX GY GZ   [m/s², rad/s]   (covariances 0, orientation
//                                                                 not provided: [0] = -1)
//   mag SEC NANOSEC FRAME_ID MX MY MZ            [T]
//
// (values as strtod reads them, so "nan" and "inf" work: a test injects bad samples by writing
// them). It waits up to 20 s for a matched reader on every topic and 0.5 s more (the readers'
// side of discovery), prints "ready", then paces the messages by their stamps at SPEED × real
// time (a message stamped 0 goes with the one before), waits 1 s for the last ones to leave and
// prints "sent N". The domain is created with the
// loopback configuration (IMUCAL_LOOPBACK_XML_FILE). It ends after at most 120 s.
// Usage: ros_ref_talker DOMAIN IMU_TOPIC MAG_TOPIC|- FILE SPEED
#include <dds/dds.h>

#include "ros2_msgs.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

namespace {

int fail(const char* what, dds_return_t rc) {
  std::fprintf(stderr, "ros_ref_talker: %s: %s\n", what, dds_strretcode(rc));
  return 1;
}

dds_entity_t makeWriter(dds_entity_t participant, const dds_topic_descriptor_t* desc, const std::string& name) {
  const dds_entity_t topic = dds_create_topic(participant, desc, ("rt" + name).c_str(), nullptr, nullptr);
  if (topic < 0) return topic;
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 5);
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(qos, 1, &xcdr1);
  const dds_entity_t w = dds_create_writer(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  return w;
}

bool waitMatched(dds_entity_t writer, std::chrono::steady_clock::time_point until) {
  while (std::chrono::steady_clock::now() < until) {
    dds_publication_matched_status_t st{};
    if (dds_get_publication_matched_status(writer, &st) == DDS_RETCODE_OK && st.current_count > 0) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: ros_ref_talker DOMAIN IMU_TOPIC MAG_TOPIC|- FILE SPEED\n");
    return 2;
  }
  using Clock = std::chrono::steady_clock;
  const auto deadline = Clock::now() + std::chrono::seconds(120);
  const auto domain = static_cast<dds_domainid_t>(std::atoi(argv[1]));
  const std::string imu_topic = argv[2];
  const std::string mag_topic = std::strcmp(argv[3], "-") == 0 ? "" : argv[3];
  std::ifstream in(argv[4]);
  if (!in) {
    std::fprintf(stderr, "ros_ref_talker: cannot read %s\n", argv[4]);
    return 2;
  }
  const double speed = std::atof(argv[5]);
  if (!(speed > 0.0)) {
    std::fprintf(stderr, "ros_ref_talker: SPEED must be positive\n");
    return 2;
  }

  std::ifstream xml_in(IMUCAL_LOOPBACK_XML_FILE);
  std::stringstream xml;
  xml << xml_in.rdbuf();
  const dds_entity_t dom = dds_create_domain(domain, xml.str().c_str());
  if (dom < 0) return fail("dds_create_domain", dom);
  const dds_entity_t participant = dds_create_participant(domain, nullptr, nullptr);
  if (participant < 0) return fail("dds_create_participant", participant);
  const dds_entity_t imu_w = makeWriter(participant, &sensor_msgs_msg_dds__Imu__desc, imu_topic);
  if (imu_w < 0) return fail("creating the Imu writer", imu_w);
  dds_entity_t mag_w = 0;
  if (!mag_topic.empty()) {
    mag_w = makeWriter(participant, &sensor_msgs_msg_dds__MagneticField__desc, mag_topic);
    if (mag_w < 0) return fail("creating the MagneticField writer", mag_w);
  }
  const auto match_until = Clock::now() + std::chrono::seconds(20);
  if (!waitMatched(imu_w, match_until) || (mag_w > 0 && !waitMatched(mag_w, match_until))) {
    std::fprintf(stderr, "ros_ref_talker: no reader matched within 20 s\n");
    dds_delete(dom);
    return 1;
  }
  // A writer matches a reader when it has learnt of the reader; the reader may learn of the writer
  // later and, BEST_EFFORT, drops what arrives before. Without this pause the first Imu message was
  // lost now and then (1 run in 12 on an idle machine; once in a ctest -j2 before) while the
  // first MagneticField came through, so it paired with the second Imu message.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  std::printf("ready\n");
  std::fflush(stdout);

  const auto t0 = Clock::now();
  long long first_ns = -1;
  long long sent = 0;
  char frame[256];
  for (std::string line; std::getline(in, line) && Clock::now() < deadline;) {
    char kind[8] = {0};
    long long sec = 0, nsec = 0;
    double v[6] = {0, 0, 0, 0, 0, 0};
    // %255s: a frame_id without spaces; "-" stands for the empty frame_id.
    const int n = std::sscanf(line.c_str(), "%7s %lld %lld %255s %lf %lf %lf %lf %lf %lf", kind, &sec, &nsec, frame,
                              &v[0], &v[1], &v[2], &v[3], &v[4], &v[5]);
    if (n < 7) continue;
    const std::string frame_id = std::strcmp(frame, "-") == 0 ? "" : frame;
    const long long stamp = sec * 1'000'000'000LL + nsec;
    if (stamp != 0) {
      if (first_ns < 0) first_ns = stamp;
      const auto due = t0 + std::chrono::nanoseconds(static_cast<long long>(static_cast<double>(stamp - first_ns) / speed));
      std::this_thread::sleep_until(due);
    }
    dds_return_t rc = 0;
    if (std::strcmp(kind, "imu") == 0 && n == 10) {
      sensor_msgs_msg_dds__Imu_ m{};
      m.header.stamp.sec = static_cast<int32_t>(sec);
      m.header.stamp.nanosec = static_cast<uint32_t>(nsec);
      m.header.frame_id = const_cast<char*>(frame_id.c_str());
      m.orientation.w = 1.0;
      m.orientation_covariance[0] = -1.0;
      m.linear_acceleration.x = v[0];
      m.linear_acceleration.y = v[1];
      m.linear_acceleration.z = v[2];
      m.angular_velocity.x = v[3];
      m.angular_velocity.y = v[4];
      m.angular_velocity.z = v[5];
      rc = dds_write(imu_w, &m);
    } else if (std::strcmp(kind, "mag") == 0 && mag_w > 0) {
      sensor_msgs_msg_dds__MagneticField_ m{};
      m.header.stamp.sec = static_cast<int32_t>(sec);
      m.header.stamp.nanosec = static_cast<uint32_t>(nsec);
      m.header.frame_id = const_cast<char*>(frame_id.c_str());
      m.magnetic_field.x = v[0];
      m.magnetic_field.y = v[1];
      m.magnetic_field.z = v[2];
      rc = dds_write(mag_w, &m);
    } else {
      continue;
    }
    if (rc < 0) return fail("dds_write", rc);
    ++sent;
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));  // the last samples on their way
  std::printf("sent %lld\n", sent);
  std::fflush(stdout);
  dds_delete(dom);
  return 0;
}
