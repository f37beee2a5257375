// Cross-process integration of the service over DDS on loopback (issue 4, Acceptance):
// `imucal simulate --publish --sensors 10` + `imucal run --source dds` converge to the
// simulator's truth for all 10 sensors, and a late-joining `imucal echo params` receives the
// current calibration of every sensor at once (TRANSIENT_LOCAL, KEEP_LAST 1 per key). Every
// process uses the repository's loopback configuration (CYCLONEDDS_URI) and a domain of its own.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace std::chrono_literals;

const std::string kImucal = IMUCAL_BINARY_DIR "/imucal";

std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

struct Proc {
  pid_t pid = -1;
  fs::path out, err;
};

struct Exit {
  int code = -1;
  int signal = 0;
};

class RunDds : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("imucal_run_dds_tests." + std::to_string(::getpid()) + "." + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    live_.reserve(16);  // start() hands out references into live_
    ::setenv("CYCLONEDDS_URI", "file://" IMUCAL_SOURCE_DIR "/config/cyclonedds-loopback.xml", 1);
  }
  void TearDown() override {
    for (Proc& p : live_) {
      if (p.pid > 0) {
        ::kill(p.pid, SIGKILL);
        int st = 0;
        ::waitpid(p.pid, &st, 0);
      }
    }
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  Proc& start(const std::vector<std::string>& args) {
    EXPECT_LT(live_.size(), live_.capacity());
    Proc p;
    const std::string n = std::to_string(live_.size());
    p.out = dir_ / ("p" + n + ".stdout");
    p.err = dir_ / ("p" + n + ".stderr");
    std::vector<std::string> argv_s{kImucal};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& s : argv_s) argv.push_back(s.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, p.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, p.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int rc = posix_spawn(&p.pid, kImucal.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    EXPECT_EQ(rc, 0) << std::strerror(rc);
    live_.push_back(p);
    return live_.back();
  }
  static Exit wait(Proc& p) {
    Exit e;
    int status = 0;
    while (::waitpid(p.pid, &status, 0) < 0 && errno == EINTR) {
    }
    p.pid = -1;
    if (WIFEXITED(status)) e.code = WEXITSTATUS(status);
    if (WIFSIGNALED(status)) e.signal = WTERMSIG(status);
    return e;
  }
  /// The last params message per "sensor/kind" in a file of JSON lines.
  static std::map<std::string, json> lastParams(const fs::path& p) {
    std::map<std::string, json> out;
    std::istringstream in(readFile(p));
    for (std::string line; std::getline(in, line);) {
      if (line.empty()) continue;
      const json j = json::parse(line);
      if (j.at("topic") != "params") continue;
      out[j.at("sensor_id").get<std::string>() + "/" + j.at("kind").get<std::string>()] = j;
    }
    return out;
  }
  fs::path dir_;
  std::vector<Proc> live_;
};

TEST_F(RunDds, TenSimulatedSensorsConvergeToTheirTruthAndALateEchoGetsEveryCalibration) {
  const std::string domain = "131";
  const fs::path truth_file = dir_ / "truth.json";
  const fs::path state = dir_ / "state.json";
  Proc& run = start({"run", "--source", "dds", "--domain", domain, "--state", state.string()});
  // 10 sensors of the service scenario at 50 Hz for 40 s of real time (2000 samples each, the
  // first 40 s of the tumble: enough for accel and mag of seeds 1..10), once the reader is matched.
  Proc& sim = start({"simulate", "--publish", "--sensors", "10", "--rate", "50", "--duration", "40",
                     "--domain", domain, "--truth", truth_file.string(), "--wait-for-reader"});
  const Exit se = wait(sim);
  ASSERT_EQ(se.code, 0) << readFile(sim.err);
  std::this_thread::sleep_for(500ms);  // the last samples through the service

  // A late joiner: it starts after every params message was written and still gets them all.
  Proc& echo = start({"echo", "params", "--json", "--domain", domain, "--timeout", "3"});
  const Exit ee = wait(echo);
  ASSERT_EQ(ee.code, 0) << readFile(echo.err);
  ASSERT_EQ(::kill(run.pid, SIGTERM), 0);
  const Exit re = wait(run);
  EXPECT_EQ(re.code, 0) << readFile(run.err);
  const std::string run_err = readFile(run.err);
  EXPECT_NE(run_err.find("imucal/raw (10 sensors)"), std::string::npos) << run_err;

  const json truth = json::parse(readFile(truth_file));
  const auto params = lastParams(echo.out);
  for (int i = 0; i < 10; ++i) {
    const std::string id = "sim" + std::to_string(i);
    for (const char* kind : {"accel", "mag"}) {
      const auto it = params.find(id + "/" + kind);
      ASSERT_NE(it, params.end()) << id << " " << kind << " missing; echo got:\n" << readFile(echo.out);
      const json& cal = it->second.at("cal");
      const json& t = truth.at("sensors").at(id).at(kind);
      for (int k = 0; k < 3; ++k) {
        const double b = cal.at("b").at(k).get<double>();
        const double sd = cal.at("b_std").at(k).get<double>();
        const double bt = t.at("b").at(k).get<double>();
        EXPECT_GT(sd, 0.0);
        EXPECT_LE(std::abs(b - bt), 4.0 * sd) << id << " " << kind << " axis " << k << ": " << b << " vs " << bt
                                               << " (std " << sd << ")";
      }
      EXPECT_GE(it->second.at("version").get<int>(), 1);
    }
  }
  // The state file holds all 10 sensors.
  const json st = json::parse(readFile(state));
  EXPECT_EQ(st.at("sensors").size(), 10U);
}

}  // namespace
