// imucal_msgs/Calibration: the ROS interface (ros/imucal_msgs/msg/Calibration.msg) and the DDS
// type imucal sends (idl/ros2.idl, imucal_msgs::msg::dds_::Calibration_) correspond field by field
// (names, order, types, array sizes) and in their constants; and the bytes a RosCalibrationWriter
// sends equal a classic-CDR encoding driven by the .msg's field list. Domain 174.
#include <imucal/estimator/units.hpp>
#include <imucal/transport/transport.hpp>

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "ros2.h"

namespace imucal {
namespace {

struct Field {
  std::string type;  ///< in the .msg's words: float64, uint8, uint32, string, std_msgs/Header
  std::string name;
  int array = 0;     ///< N of T[N]; 0: not an array
};

struct Interface {
  std::vector<Field> fields;
  std::map<std::string, std::pair<std::string, long>> constants;  ///< name → (type, value)
};

std::string readText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A .msg: "TYPE NAME" or "TYPE[N] NAME" fields and "TYPE NAME = VALUE" constants; '#' comments.
Interface parseMsg(const std::string& text) {
  Interface out;
  std::istringstream in(text);
  const std::regex field(R"(^\s*([A-Za-z0-9_/]+)(?:\[(\d+)\])?\s+([a-z][a-z0-9_]*)\s*$)");
  const std::regex constant(R"(^\s*([A-Za-z0-9_]+)\s+([A-Z][A-Z0-9_]*)\s*=\s*(-?\d+)\s*$)");
  for (std::string line; std::getline(in, line);) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::smatch m;
    if (std::regex_match(line, m, constant)) {
      out.constants[m[2]] = {m[1], std::stol(m[3])};
    } else if (std::regex_match(line, m, field)) {
      out.fields.push_back({m[1], m[3], m[2].matched ? std::stoi(m[2]) : 0});
    } else {
      ADD_FAILURE() << "Calibration.msg: cannot parse '" << line << "'";
    }
  }
  return out;
}

/// idl/ros2.idl's struct imucal_msgs::msg::dds_::Calibration_ and its module Calibration_Constants.
Interface parseIdl(const std::string& text) {
  Interface out;
  const auto mod = text.find("module imucal_msgs");
  EXPECT_NE(mod, std::string::npos);
  const auto cst = text.find("module Calibration_Constants", mod);
  EXPECT_NE(cst, std::string::npos);
  const std::string consts = text.substr(cst, text.find("};", cst) - cst);
  const std::regex constant(R"(const\s+(\w+)\s+(\w+)\s*=\s*(-?\d+)\s*;)");
  for (auto it = std::sregex_iterator(consts.begin(), consts.end(), constant); it != std::sregex_iterator(); ++it) {
    out.constants[(*it)[2]] = {(*it)[1], std::stol((*it)[3])};
  }
  const auto dds = text.find("module dds_", cst);
  const auto st = text.find("struct Calibration_", dds);
  EXPECT_NE(st, std::string::npos);
  const auto open = text.find('{', st);
  const std::string body = text.substr(open + 1, text.find("};", open) - open - 1);
  const std::regex field(R"(([A-Za-z0-9_:]+)\s+(\w+)\s*(?:\[(\d+)\])?\s*;)");
  for (auto it = std::sregex_iterator(body.begin(), body.end(), field); it != std::sregex_iterator(); ++it) {
    out.fields.push_back({(*it)[1], (*it)[2], (*it)[3].matched ? std::stoi((*it)[3]) : 0});
  }
  return out;
}

/// The IDL type rosidl makes of a .msg type.
std::string idlType(const std::string& msg) {
  static const std::map<std::string, std::string> k{{"float64", "double"},
                                                    {"uint8", "uint8"},
                                                    {"uint32", "uint32"},
                                                    {"string", "string"},
                                                    {"std_msgs/Header", "std_msgs::msg::dds_::Header_"}};
  const auto it = k.find(msg);
  return it == k.end() ? "?" + msg : it->second;
}

const std::string kSource = IMUCAL_SOURCE_DIR;

TEST(RosCalibrationMsg, FieldsAndConstantsCorrespondToTheDdsType) {
  const Interface msg = parseMsg(readText(kSource + "/ros/imucal_msgs/msg/Calibration.msg"));
  const Interface idl = parseIdl(readText(kSource + "/idl/ros2.idl"));
  ASSERT_EQ(msg.fields.size(), 19U);  // header, sensor_id, kind, version and 15 of the calibration
  ASSERT_EQ(msg.fields.size(), idl.fields.size());
  for (std::size_t i = 0; i < msg.fields.size(); ++i) {
    SCOPED_TRACE("field " + std::to_string(i) + " " + msg.fields[i].name);
    EXPECT_EQ(msg.fields[i].name, idl.fields[i].name);
    EXPECT_EQ(idlType(msg.fields[i].type), idl.fields[i].type);
    EXPECT_EQ(msg.fields[i].array, idl.fields[i].array);
  }
  ASSERT_EQ(msg.constants.size(), 3U);
  EXPECT_EQ(msg.constants, idl.constants);
  // And the generated C constants are those values.
  EXPECT_EQ(msg.constants.at("KIND_ACCEL").second, imucal_msgs_msg_Calibration_Constants_KIND_ACCEL);
  EXPECT_EQ(msg.constants.at("KIND_GYRO").second, imucal_msgs_msg_Calibration_Constants_KIND_GYRO);
  EXPECT_EQ(msg.constants.at("KIND_MAG").second, imucal_msgs_msg_Calibration_Constants_KIND_MAG);
}

/// Classic CDR, little-endian, alignment relative to the first byte after the 4-byte header.
class Cdr {
 public:
  void u8(std::uint8_t v) { put(&v, 1); }
  void u32(std::uint32_t v) { put(&v, 4); }
  void i32(std::int32_t v) { put(&v, 4); }
  void f64(double v) { put(&v, 8); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size() + 1));
    b_.insert(b_.end(), s.begin(), s.end());
    b_.push_back(0);
  }
  [[nodiscard]] std::vector<unsigned char> bytes() const {
    std::vector<unsigned char> out{0x00, 0x01, 0x00, 0x00};
    out.insert(out.end(), b_.begin(), b_.end());
    return out;
  }

 private:
  void put(const void* v, std::size_t n) {
    while (b_.size() % n != 0) b_.push_back(0);
    const auto* p = static_cast<const unsigned char*>(v);
    b_.insert(b_.end(), p, p + n);
  }
  std::vector<unsigned char> b_;
};

std::vector<double> row(const Mat3& m) {
  std::vector<double> v;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) v.push_back(m(r, c));
  return v;
}
std::vector<double> row(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

TEST(RosCalibrationMsg, TheWireIsTheClassicCdrOfTheMsgFieldsInSi) {
  ::unsetenv("CYCLONEDDS_URI");
  transport::Participant participant(174);
  const std::string topic = "rt/imucal/wire/calibration/mag";
  transport::RosCalibrationWriter writer(participant, transport::EndpointOptions{std::nullopt, std::nullopt, topic});
  // A raw reader of the same topic (latched QoS, XCDR1) that takes the serialized sample.
  const dds_entity_t t = dds_create_topic(participant.handle(), &imucal_msgs_msg_dds__Calibration__desc, topic.c_str(),
                                          nullptr, nullptr);
  ASSERT_GT(t, 0) << dds_strretcode(t);
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(q, 1, &xcdr1);
  const dds_entity_t reader = dds_create_reader(participant.handle(), t, q, nullptr);
  dds_delete_qos(q);
  ASSERT_GT(reader, 0) << dds_strretcode(reader);

  transport::RosCalibrationMessage m;
  m.stamp = {1'766'000'000, 123'456'789};
  m.frame_id = "imu0_link";
  m.sensor_id = "imu0";
  m.kind = Sensor::mag;
  m.version = 7;
  for (int i = 0; i < 9; ++i) {
    m.cal.A(i / 3, i % 3) = 1.0 + 0.01 * i;
    m.cal.A_std(i / 3, i % 3) = 0.001 * (i + 1);
  }
  m.cal.b = Vec3(11.5, -3.25, 40.125);  // µT
  m.cal.b_std = Vec3(0.5, 0.25, 0.75);
  m.cal.radius = 48.1;
  m.cal.gyro_bias_dps = Vec3(0.5, -1.5, 2.0);
  m.cal.gyro_scale = Vec3(1.01, 0.99, 1.02);
  m.cal.gyro_bias_std_dps = Vec3(0.01, 0.02, 0.03);
  m.cal.gyro_scale_std = Vec3(0.001, 0.002, 0.003);
  m.cal.gyro_temp_ref_c = 25.5;
  m.cal.gyro_temp_slope_dps_per_c = Vec3(0.01, -0.02, 0.005);
  m.cal.gyro_temp_slope_std_dps_per_c = Vec3(0.001, 0.002, 0.0005);
  m.quality = {0.83, 2.37, 4321.0};
  writer.write(m);

  ddsi_serdata* sd = nullptr;
  dds_sample_info_t si{};
  dds_return_t n = 0;
  for (int i = 0; i < 200 && n == 0; ++i) {
    n = dds_takecdr(reader, &sd, 1, &si, DDS_ANY_STATE);
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(n, 1) << dds_strretcode(n);
  std::vector<unsigned char> wire(ddsi_serdata_size(sd));
  ddsi_serdata_to_ser(sd, 0, wire.size(), wire.data());
  ddsi_serdata_unref(sd);

  // The values each .msg field holds, in the .msg's units (SI: T for the mag, rad/s for the gyro).
  const double T = 1e-6;
  const double R = kDegToRad;
  std::map<std::string, std::vector<double>> values{
      {"matrix", row(m.cal.A)},
      {"bias", row(Vec3(m.cal.b * T))},
      {"radius", {m.cal.radius * T}},
      {"matrix_std", row(m.cal.A_std)},
      {"bias_std", row(Vec3(m.cal.b_std * T))},
      {"gyro_bias", row(Vec3(m.cal.gyro_bias_dps * R))},
      {"gyro_scale", row(m.cal.gyro_scale)},
      {"gyro_bias_std", row(Vec3(m.cal.gyro_bias_std_dps * R))},
      {"gyro_scale_std", row(m.cal.gyro_scale_std)},
      {"gyro_temp_ref", {m.cal.gyro_temp_ref_c}},
      {"gyro_temp_slope", row(Vec3(m.cal.gyro_temp_slope_dps_per_c * R))},
      {"gyro_temp_slope_std", row(Vec3(m.cal.gyro_temp_slope_std_dps_per_c * R))},
      {"coverage", {m.quality.coverage}},
      {"residual", {m.quality.residual * T}},
      {"samples", {m.quality.samples}},
  };
  const Interface msg = parseMsg(readText(kSource + "/ros/imucal_msgs/msg/Calibration.msg"));
  Cdr cdr;
  for (const Field& f : msg.fields) {
    SCOPED_TRACE(f.name);
    if (f.type == "std_msgs/Header") {
      cdr.i32(m.stamp.sec);
      cdr.u32(m.stamp.nanosec);
      cdr.str(m.frame_id);
    } else if (f.name == "sensor_id") {
      cdr.str(m.sensor_id);
    } else if (f.name == "kind") {
      ASSERT_EQ(f.type, "uint8");
      cdr.u8(static_cast<std::uint8_t>(msg.constants.at("KIND_MAG").second));
    } else if (f.name == "version") {
      ASSERT_EQ(f.type, "uint32");
      cdr.u32(m.version);
    } else {
      ASSERT_EQ(f.type, "float64");
      ASSERT_TRUE(values.count(f.name)) << "a field this test does not know";
      const std::vector<double>& v = values.at(f.name);
      ASSERT_EQ(v.size(), static_cast<std::size_t>(std::max(f.array, 1)));
      for (double x : v) cdr.f64(x);
      values.erase(f.name);
    }
  }
  EXPECT_TRUE(values.empty()) << values.size() << " values of no .msg field";
  EXPECT_EQ(wire, cdr.bytes());
}

}  // namespace
}  // namespace imucal
