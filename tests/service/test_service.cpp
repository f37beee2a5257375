// The calibration service of `imucal run` (service/src/service.cpp) and its state file
// (service/src/state_file.cpp), in process: on the simulator's service scenario it converges to the
// simulation truth and accepts only calibrated estimates; a replayed file gives the pipeline's
// own result; a saved and restored state continues with the same accepted calibration; a corrupt
// state is rejected with the field that is wrong.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <imucal/estimator/ellipsoid_mle.hpp>
#include <imucal/hardware/replay_source.hpp>
#include <imucal/hardware/sample_csv.hpp>
#include <imucal/simulation/scenario.hpp>
#include <imucal/version.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include <imucal/service/run_loop.hpp>
#include <imucal/service/service.hpp>
#include <imucal/service/json_guard.hpp>
#include <imucal/service/span_clock.hpp>
#include <imucal/service/state_file.hpp>

#include "scenario_steps.hpp"

#include <sys/wait.h>
#include <unistd.h>

namespace imucal::service {
namespace {

namespace fs = std::filesystem;

struct Truth {
  sim::SensorTruth accel, mag;
  sim::GyroTruth gyro;
};

Truth truthOf(std::uint64_t seed) {
  sim::ScenarioOptions so = sim::defaultServiceScenario();
  so.base.seed = seed;
  auto g = sim::ScenarioGenerator::create(so);
  EXPECT_TRUE(g.ok());
  return {g.value().accel(), g.value().mag(), g.value().gyro()};
}

/// The document with the checksum the reader computes for its content (the one it reports in
/// its mismatch message), as a file written by another version would have.
nlohmann::json withContentChecksum(nlohmann::json doc) {
  const auto mismatch = decodeState(doc.dump(), "s.json");
  if (mismatch.ok()) return doc;
  const std::string& msg = mismatch.error();
  const std::size_t from = msg.find("content ") + 8;
  doc["checksum"] = msg.substr(from, msg.find(')', from) - from);
  return doc;
}

/// Counts what the service emits, and keeps the last of each.
class RecordingSink final : public ServiceSink {
 public:
  void onParams(const ParamsUpdate& p) override {
    ++params;
    last_params[index(p.kind)] = *p.accepted;
    versions[index(p.kind)].push_back(p.accepted->version);
  }
  void onStatus(const StatusUpdate& s) override {
    ++status[index(s.kind)];
    last_state[index(s.kind)] = s.state;
    EXPECT_FALSE(s.reason.empty());
  }
  void onCorrected(std::string_view /*sensor_id*/, const CorrectedSample& c) override {
    ++corrected;
    auto has = [&](Channel ch) { return c.has(ch); };
    const bool finite = (!has(Channel::accel) || (c.accel_g.allFinite() && c.accel_unit.allFinite())) &&
                        (!has(Channel::gyro) || c.gyro_rad_s.allFinite()) &&
                        (!has(Channel::mag) || (c.mag_uT.allFinite() && c.mag_unit.allFinite()));
    if (!finite) ++nonfinite_corrected;
    if (!has(Channel::accel)) ++without_accel;
    if (!has(Channel::mag)) ++without_mag;
    if (c.accepted[0]) {
      ++accel_corrected;
      accel_norm_sq_err += (c.accel_g.norm() - 1.0) * (c.accel_g.norm() - 1.0);
    }
    if (c.allAccepted()) ++all_accepted;
  }
  std::size_t params = 0, corrected = 0, accel_corrected = 0, all_accepted = 0;
  std::size_t nonfinite_corrected = 0, without_accel = 0, without_mag = 0;
  std::array<std::size_t, 3> status{};
  std::array<OnlineState, 3> last_state{};
  std::array<Accepted, 3> last_params;
  std::array<std::vector<std::uint64_t>, 3> versions;
  double accel_norm_sq_err = 0.0;
};

/// RMS relative error of |A·(m − b)| over noise-free points of the true ellipsoid.
double normErrorOnTruth(const EllipsoidCalibration& cal, const sim::SensorTruth& t, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  double sq = 0.0;
  const int N = 500;
  for (int i = 0; i < N; ++i) {
    const Vec3 u = Vec3(n(rng), n(rng), n(rng)).normalized();
    const Vec3 m = t.D * (t.radius() * u) + t.b;
    const double e = cal.correct(m).norm() / cal.radius - 1.0;
    sq += e * e;
  }
  return std::sqrt(sq / N);
}

TEST(ServiceOptions, ValidateRefusesWhatTheServiceCannotRunWith) {
  EXPECT_FALSE(ServiceOptions{}.validate().has_value());
  ServiceOptions o;
  o.online.accel_radius = -1.0;
  EXPECT_NE(o.validate().value_or("").find("accel_radius"), std::string::npos);
  o = ServiceOptions{};
  o.change_fraction = 0.0;
  EXPECT_NE(o.validate().value_or("").find("change_fraction"), std::string::npos);
  o = ServiceOptions{};
  o.status_period_s = std::nan("");
  EXPECT_NE(o.validate().value_or("").find("status_period_s"), std::string::npos);
  o = ServiceOptions{};
  o.gyro_gate.scale_std_max = 0.0;
  EXPECT_NE(o.validate().value_or("").find("gyro gate"), std::string::npos);
  o = ServiceOptions{};
  o.mag_field_uT = -48.0;
  EXPECT_NE(o.validate().value_or("").find("mag_field_uT"), std::string::npos);
}

TEST(Service, SimulatorScenarioConvergesToTheTruthWithinItsStandardDeviations) {
  const std::uint64_t seed = 11;
  const auto steps = scenario(seed, 165.0);  // both tumbles, the disturbance, both still periods
  const Truth truth = truthOf(seed);
  RecordingSink sink;
  Service svc(ServiceOptions{}, sink);
  for (const auto& st : steps) svc.update("imu0", st.sample);

  const Accepted* acc = svc.accepted("imu0", Sensor::accel);
  const Accepted* mag = svc.accepted("imu0", Sensor::mag);
  const Accepted* gyr = svc.accepted("imu0", Sensor::gyro);
  ASSERT_TRUE(acc && mag && gyr);
  ASSERT_TRUE(acc->valid && mag->valid && gyr->valid);
  EXPECT_TRUE(acc->current && mag->current);
  for (int i = 0; i < 3; ++i) {
    // The accepted bias is within 4 of its own standard deviations of the truth.
    EXPECT_LE(std::abs(acc->est.cal.b(i) - truth.accel.b(i)), 4.0 * acc->est.cal.b_std(i)) << "accel axis " << i;
    EXPECT_LE(std::abs(mag->est.cal.b(i) - truth.mag.b(i)), 4.0 * mag->est.cal.b_std(i)) << "mag axis " << i;
    EXPECT_GT(acc->est.cal.b_std(i), 0.0);
  }
  // The shape: the corrected norm of noise-free truth points within 1 % (σ = 5 %, N ≈ 5000).
  EXPECT_LT(normErrorOnTruth(acc->est.cal.ellipsoid(), truth.accel, 1), 0.01);
  EXPECT_LT(normErrorOnTruth(mag->est.cal.ellipsoid(), truth.mag, 2), 0.01);
  // Gyro: bias of the last sample (with its random walk) and scale.
  const Vec3 bias_true = steps.back().gyro_bias_dps;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(std::abs(gyr->est.cal.gyro_bias_dps(i) - bias_true(i)), 0.1) << "gyro bias axis " << i;
    EXPECT_LE(std::abs(gyr->est.cal.gyro_scale(i) - truth.gyro.scale(i)), 0.01) << "gyro scale axis " << i;
    EXPECT_LE(gyr->est.cal.gyro_bias_std_dps(i), ServiceOptions{}.gyro_gate.bias_std_max_dps);
  }

  // Every sample corrected; a status per second and kind; params only on accepted changes, with
  // versions 1, 2, 3, ... per kind.
  EXPECT_EQ(sink.corrected, steps.size());
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_NEAR(static_cast<double>(sink.status[k]), 165.0, 2.0) << name(kSensors[k]);
    ASSERT_FALSE(sink.versions[k].empty());
    for (std::size_t i = 0; i < sink.versions[k].size(); ++i) EXPECT_EQ(sink.versions[k][i], i + 1);
  }
  EXPECT_EQ(sink.params, acc->version + mag->version + gyr->version);
  EXPECT_EQ(sink.last_state[0], OnlineState::calibrated);
  // Accepted accel corrects to |a| = 1 g within the noise (5 % of 1 g per axis).
  ASSERT_GT(sink.accel_corrected, 1000U);
  EXPECT_LT(std::sqrt(sink.accel_norm_sq_err / static_cast<double>(sink.accel_corrected)), 0.07);
  EXPECT_GT(sink.all_accepted, 1000U);
  // The version rule keeps republishing rare: far fewer versions than solves.
  EXPECT_LT(acc->version, 30U);
}

TEST(Service, NothingIsAcceptedBeforeTheEstimatorIsCalibrated) {
  // The first 2 s of tumbling are too few samples for the gates: the raw values pass through,
  // flagged not accepted, and no params are published.
  const auto steps = scenario(5, 2.0);
  RecordingSink sink;
  Service svc(ServiceOptions{}, sink);
  for (const auto& st : steps) svc.update("imu0", st.sample);
  EXPECT_EQ(sink.params, 0U);
  EXPECT_EQ(sink.accel_corrected, 0U);
  EXPECT_EQ(sink.corrected, steps.size());
  EXPECT_FALSE(svc.accepted("imu0", Sensor::accel)->valid);
  EXPECT_NE(sink.last_state[0], OnlineState::calibrated);
}

TEST(Service, AnAcceptedMagIsNoLongerCurrentOnceItsDriftOutgrowsTheGate) {
  // The hard-iron drift model grows the mag bias covariance while the sensor rests (no sample
  // accepted, no solve): after long enough the estimator is no longer `calibrated`, and the
  // service must say so (the accepted calibration stays in use, marked not current, new version).
  ServiceOptions o;
  o.online.mag_bias_walk = 5e-4;  // [radius/√s]: 25× the default, so that an hour suffices
  o.online.mag_bias_wander = 0.03;
  const auto steps = scenario(6, 150.0);
  RecordingSink sink;
  Service svc(o, sink);
  for (const auto& st : steps) svc.update("imu0", st.sample);
  const Accepted before = *svc.accepted("imu0", Sensor::mag);
  ASSERT_TRUE(before.valid && before.current) << "mag not accepted after 150 s";
  ASSERT_EQ(svc.pipeline("imu0")->run().mag->estimate().state, OnlineState::calibrated);
  const std::uint64_t solves = svc.pipeline("imu0")->run().mag->counters().solves;
  // An hour at rest: the last sample again and again, 20 ms apart.
  Sample still = steps.back().sample;
  for (int i = 0; i < 180'000; ++i) {
    still.t_ns += 20'000'000;
    svc.update("imu0", still);
  }
  const OnlineEllipsoid& mag = *svc.pipeline("imu0")->run().mag;
  ASSERT_EQ(mag.counters().solves, solves) << "the still samples were accepted";
  ASSERT_GT(mag.counters().drift_refreshes, 0U);
  ASSERT_EQ(mag.estimate().state, OnlineState::converging) << mag.estimate().reason;
  const Accepted* after = svc.accepted("imu0", Sensor::mag);
  EXPECT_TRUE(after->valid);
  EXPECT_FALSE(after->current);
  EXPECT_EQ(after->version, before.version + 1);
  EXPECT_EQ(after->est.cal.b, before.est.cal.b);  // still the calibration in use
}

TEST(Service, ManySensorsEachGetTheirOwnPipeline) {
  RecordingSink sink;
  Service svc(ServiceOptions{}, sink);
  const auto a = scenario(1, 70.0);
  const auto b = scenario(2, 70.0);
  for (std::size_t i = 0; i < a.size(); ++i) {
    svc.update("imu-a", a[i].sample);
    svc.update("imu-b", b[i].sample);
  }
  ASSERT_EQ(svc.sensors(), 2U);
  const Truth ta = truthOf(1), tb = truthOf(2);
  const Accepted* aa = svc.accepted("imu-a", Sensor::mag);
  const Accepted* ab = svc.accepted("imu-b", Sensor::mag);
  ASSERT_TRUE(aa->valid && ab->valid);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(std::abs(aa->est.cal.b(i) - ta.mag.b(i)), 4.0 * aa->est.cal.b_std(i));
    EXPECT_LE(std::abs(ab->est.cal.b(i) - tb.mag.b(i)), 4.0 * ab->est.cal.b_std(i));
  }
}

/// Every accepted accel and mag bias within 4σ of the truth of scenario(seed, ...).
void expectBiasesWithin4Sigma(const Service& svc, std::uint64_t seed) {
  const Truth t = truthOf(seed);
  for (Sensor k : {Sensor::accel, Sensor::mag}) {
    const Accepted* a = svc.accepted("imu0", k);
    ASSERT_TRUE(a != nullptr && a->valid) << name(k);
    ASSERT_TRUE(a->est.cal.A.allFinite() && a->est.cal.b.allFinite()) << name(k);
    const sim::SensorTruth& tk = k == Sensor::accel ? t.accel : t.mag;
    for (int i = 0; i < 3; ++i) EXPECT_LE(std::abs(a->est.cal.b(i) - tk.b(i)), 4.0 * a->est.cal.b_std(i)) << name(k);
  }
}

TEST(Service, ValuesBeyondAnySensorsRangeAreLeftOutAndCannotSpoilTheState) {
  // As from a broken or hostile publisher on imucal/raw: a few samples with one huge but finite
  // component (1e80 g would overflow the ellipsoid's moments to infinity, and the saved state
  // would no longer load). The channel is left out before the estimators and the correction.
  RecordingSink sink;
  Service svc(ServiceOptions{}, sink);
  const auto steps = scenario(4, 70.0);
  std::uint64_t far_accel = 0, far_mag = 0, spoilt = 0;
  for (std::size_t i = 0; i < steps.size(); ++i) {
    Sample x = steps[i].sample;
    const bool accel = i % 97 == 5, mag = i % 89 == 7, gyro = i % 83 == 9;
    if (accel) x.accel_g(0) = 1e80;
    if (mag) x.mag_uT(1) = -1e200;
    if (gyro) x.gyro_dps(2) = 2.0 * FullScale{}.gyro_dps;
    svc.update("imu0", x);
    far_accel += accel ? 1 : 0;
    far_mag += mag ? 1 : 0;
    spoilt += accel || mag || gyro ? 1 : 0;
  }
  ASSERT_GT(far_accel, 5U);
  EXPECT_EQ(svc.summary().front().out_of_range, spoilt);
  EXPECT_EQ(svc.summary().front().nonfinite, 0U);
  EXPECT_EQ(sink.without_accel, far_accel);  // corrected without the channel, never with 1e80
  EXPECT_EQ(sink.without_mag, far_mag);
  EXPECT_EQ(sink.nonfinite_corrected, 0U);
  // The state saved now loads again, and the calibration converged as without those samples.
  const auto decoded = decodeState(encodeState(svc.saveState()).value(), "s.json");
  ASSERT_TRUE(decoded.ok()) << decoded.error();
  expectBiasesWithin4Sigma(svc, 4);
}

TEST(Service, NonFiniteSamplesAreRejectedAndCountedAndNeverReachAnEstimate) {
  // As from a foreign publisher on imucal/raw: a NaN or an infinity in one channel of a few
  // samples. Each estimator that takes that channel rejects the sample and counts it (the gyro
  // filter rejects the whole sample), and the calibration converges as without them.
  RecordingSink sink;
  Service svc(ServiceOptions{}, sink);
  const auto steps = scenario(3, 70.0);
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  std::uint64_t bad_accel = 0, bad_mag = 0, spoilt = 0, bad_while_gyro = 0;
  for (std::size_t i = 0; i < steps.size(); ++i) {
    Sample x = steps[i].sample;
    const bool spoil_accel = i % 97 == 50, spoil_mag = i % 89 == 40, spoil_gyro = i % 83 == 30;
    if (spoil_accel) x.accel_g(1) = nan;
    if (spoil_mag) x.mag_uT(2) = -inf;
    if (spoil_gyro) x.gyro_dps(0) = nan;
    const OnlinePipeline* p = svc.pipeline("imu0");
    const bool gyro_running = p != nullptr && p->run().gyro.has_value();
    svc.update("imu0", x);
    bad_accel += spoil_accel ? 1 : 0;
    bad_mag += spoil_mag ? 1 : 0;
    spoilt += spoil_accel || spoil_mag || spoil_gyro ? 1 : 0;
    if (gyro_running && (spoil_accel || spoil_mag || spoil_gyro)) ++bad_while_gyro;
  }
  const OnlineRun& run = svc.pipeline("imu0")->run();
  ASSERT_TRUE(run.accel && run.mag && run.gyro);
  EXPECT_GT(bad_while_gyro, 10U);
  EXPECT_EQ(svc.summary().front().nonfinite, spoilt);  // what `imucal run` reports per sensor
  EXPECT_EQ(run.accel->counters().rejected_nonfinite, bad_accel);
  // Their corrected samples leave the spoilt channel out instead of publishing a NaN.
  EXPECT_EQ(sink.nonfinite_corrected, 0U);
  EXPECT_EQ(sink.without_accel, bad_accel);
  EXPECT_EQ(sink.without_mag, bad_mag);
  EXPECT_EQ(run.mag->counters().rejected_nonfinite, bad_mag);
  EXPECT_EQ(run.gyro->counters().rejected_nonfinite, static_cast<std::int64_t>(bad_while_gyro));
  const GyroEstimate g = run.gyro->estimate();
  EXPECT_TRUE(g.bias_dps.allFinite() && g.scale.allFinite() && run.gyro->covariance().allFinite());
  expectBiasesWithin4Sigma(svc, 3);
}

TEST(Service, AChannelThatAppearsLaterGetsItsEstimatorAndIsSaved) {
  // A magnetometer (and a gyro) not ready at boot: the first 5 s of samples carry only the
  // accelerometer, the next 5 s a NaN magnetometer (no estimator for a channel without a finite
  // value yet). Every kind is then calibrated as usual, and the state records the channels.
  RecordingSink sink;
  Service svc(ServiceOptions{}, sink);
  const auto steps = scenario(6, 140.0);
  const std::uint8_t accel_only = static_cast<std::uint8_t>(Channel::time) | static_cast<std::uint8_t>(Channel::accel);
  bool checked_early = false;
  for (const auto& st : steps) {
    Sample x = st.sample;
    const double t_s = static_cast<double>(x.t_ns - steps.front().sample.t_ns) * 1e-9;
    if (t_s < 5.0) x.present = static_cast<std::uint8_t>(x.present & accel_only);
    if (t_s >= 5.0 && t_s < 10.0) x.mag_uT(0) = std::nan("");
    svc.update("imu0", x);
    if (!checked_early && t_s >= 9.9) {
      checked_early = true;
      const OnlinePipeline* p = svc.pipeline("imu0");
      EXPECT_FALSE(p->run().mag.has_value()) << "a NaN-only channel got an estimator";
      EXPECT_EQ(p->channels() & static_cast<std::uint8_t>(Channel::mag), 0);
      EXPECT_NE(p->channels() & static_cast<std::uint8_t>(Channel::gyro), 0);
    }
  }
  ASSERT_TRUE(checked_early);
  const OnlineRun& run = svc.pipeline("imu0")->run();
  ASSERT_TRUE(run.accel && run.mag && run.gyro);
  const Accepted* gyr = svc.accepted("imu0", Sensor::gyro);
  ASSERT_TRUE(gyr != nullptr && gyr->valid) << "the gyro was never calibrated";
  expectBiasesWithin4Sigma(svc, 6);
  // The saved state names every channel seen, and a restored service goes on with all three.
  const ServiceState saved = svc.saveState();
  ASSERT_EQ(saved.sensors.size(), 1U);
  EXPECT_NE(saved.sensors[0].channels & static_cast<std::uint8_t>(Channel::mag), 0);
  const auto decoded = decodeState(encodeState(saved).value(), "s.json");
  ASSERT_TRUE(decoded.ok()) << decoded.error();
  NullSink none;
  Service again(ServiceOptions{}, none);
  ASSERT_FALSE(again.restore(decoded.value()));
  const OnlineRun& back = again.pipeline("imu0")->run();
  EXPECT_TRUE(back.accel && back.mag && back.gyro);
}

/// The entries of a folder whose name starts with prefix (temporary files of a save).
std::vector<std::string> entriesStartingWith(const fs::path& dir, const std::string& prefix) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind(prefix, 0) == 0) out.push_back(n);
  }
  return out;
}

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class ServiceFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("imucal_service_tests." + std::to_string(::getpid()) + "." + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path dir_;
};

TEST_F(ServiceFiles, ReplayAtFullSpeedGivesThePipelinesOwnResult) {
  // Record 150 s of the scenario to a CSV, replay it through the service loop at --speed max and
  // compare with OnlinePipeline over the same file's samples: the same estimates to the bit.
  const fs::path csv = dir_ / "rec.csv";
  {
    std::ofstream out(csv, std::ios::binary);
    const auto steps = scenario(4, 150.0);
    auto w = hw::SampleCsvWriter::create(out, steps.front().sample.present);
    ASSERT_TRUE(w.ok());
    hw::SampleCsvWriter writer = std::move(w).value();
    for (const auto& st : steps) ASSERT_TRUE(writer.write(st.sample));
  }
  auto log = hw::readSampleCsv(csv, {});
  ASSERT_TRUE(log.ok());
  std::uint8_t channels = 0;
  for (const Sample& s : log.value().samples) channels |= s.present;
  OnlinePipeline direct(OnlineSettings{}, channels);
  for (const Sample& s : log.value().samples) direct.update(s);
  direct.finish();

  hw::ReplayOptions ro;
  ro.path = csv;
  auto src = hw::ReplaySource::open(ro);
  ASSERT_TRUE(src.ok());
  NullSink sink;
  Service svc(ServiceOptions{}, sink);
  RunLoopOptions lo;
  lo.speed = 0.0;
  RunStop stop;
  const RunLoopResult res = runSourceLoop(svc, *src.value(), lo, stop);
  ASSERT_TRUE(res.ok) << res.error;
  EXPECT_EQ(res.samples, log.value().samples.size());
  const OnlineRun& run = svc.pipeline("imu0")->run();
  const OnlineRun& ref = direct.run();
  ASSERT_TRUE(run.accel && run.mag && run.gyro && ref.gyro);
  EXPECT_EQ(run.accel->estimate().cal.A, ref.accel->estimate().cal.A);
  EXPECT_EQ(run.accel->estimate().cal.b, ref.accel->estimate().cal.b);
  EXPECT_EQ(run.mag->estimate().cal.b, ref.mag->estimate().cal.b);
  EXPECT_EQ(run.gyro->estimate().bias_dps, ref.gyro->estimate().bias_dps);
  // What the service accepted is the pipeline's final calibrated estimate, or within
  // change_fraction of its std.
  const Accepted* acc = svc.accepted("imu0", Sensor::accel);
  ASSERT_TRUE(acc->valid);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(std::abs(acc->est.cal.b(i) - ref.accel->estimate().cal.b(i)), 0.5 * ref.accel->estimate().bias_std(i) + 1e-15);
  }
}

TEST_F(ServiceFiles, SavedStateResumesWithTheSameAcceptedCalibration) {
  const auto steps = scenario(6, 150.0);
  const std::size_t cut = 4500;  // 90 s: everything accepted, in the second tumble
  NullSink sink;
  Service whole(ServiceOptions{}, sink);
  Service first(ServiceOptions{}, sink);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    whole.update("imu0", steps[i].sample);
    if (i < cut) first.update("imu0", steps[i].sample);
  }
  const fs::path file = dir_ / "state.json";
  ASSERT_FALSE(saveStateFile(file, first.saveState()).has_value());
  EXPECT_TRUE(entriesStartingWith(dir_, "state.json.tmp").empty());
  auto loaded = loadStateFile(file);
  ASSERT_TRUE(loaded.ok()) << loaded.error();
  ASSERT_TRUE(loaded.value().has_value());
  // The hard-iron drift model's state is in the file (default bias_walk > 0: it has grown).
  const ServiceState saved = first.saveState();
  const OnlineEllipsoidState& saved_mag = *saved.sensors.at(0).mag;
  const OnlineEllipsoidState& read_mag = *loaded.value()->sensors.at(0).mag;
  EXPECT_GT(saved_mag.drift_e, 0.0);
  EXPECT_EQ(read_mag.drift_e, saved_mag.drift_e);
  EXPECT_EQ(read_mag.drift_g, saved_mag.drift_g);
  EXPECT_EQ(read_mag.drift_var, saved_mag.drift_var);
  EXPECT_EQ(read_mag.counters.drift_refreshes, saved_mag.counters.drift_refreshes);
  // So are the gyro filter's consider parameters: the calibrations' error covariances and their
  // cross-covariance with its state (the pipeline hands it the ellipsoids' covariances).
  const GyroFilterState& saved_gyro = *saved.sensors.at(0).gyro;
  const GyroFilterState& read_gyro = *loaded.value()->sensors.at(0).gyro;
  ASSERT_TRUE(saved_gyro.consider);
  EXPECT_FALSE(saved_gyro.P_xc.isZero(0.0));
  EXPECT_TRUE(read_gyro.consider);
  EXPECT_EQ(read_gyro.P_xc, saved_gyro.P_xc);
  EXPECT_EQ(read_gyro.C_accel, saved_gyro.C_accel);
  EXPECT_EQ(read_gyro.C_mag, saved_gyro.C_mag);
  RecordingSink rsink;
  Service second(ServiceOptions{}, rsink);
  ASSERT_FALSE(second.restore(*loaded.value()).has_value());
  EXPECT_EQ(second.pipeline("imu0")->run().gyro->calibrationCrossCovariance(),
            first.pipeline("imu0")->run().gyro->calibrationCrossCovariance());
  second.publishAccepted();
  // Right after the restore: the same accepted calibrations, versions included.
  for (Sensor k : kSensors) {
    const Accepted* a = first.accepted("imu0", k);
    const Accepted* b = second.accepted("imu0", k);
    ASSERT_TRUE(a->valid) << name(k);
    EXPECT_EQ(a->version, b->version) << name(k);
    EXPECT_EQ(a->est.cal.A, b->est.cal.A) << name(k);
    EXPECT_EQ(a->est.cal.b, b->est.cal.b) << name(k);
    EXPECT_EQ(a->est.cal.gyro_bias_dps, b->est.cal.gyro_bias_dps) << name(k);
    EXPECT_EQ(a->est.cal.b_std, b->est.cal.b_std) << name(k);
    EXPECT_EQ(rsink.last_params[index(k)].version, a->version);
  }
  EXPECT_EQ(second.pipeline("imu0")->samples(), static_cast<std::int64_t>(cut));
  for (std::size_t i = cut; i < steps.size(); ++i) second.update("imu0", steps[i].sample);
  // The ellipsoids' state is restored exactly: the continued run equals the uninterrupted one.
  const OnlineRun& w = whole.pipeline("imu0")->run();
  const OnlineRun& s = second.pipeline("imu0")->run();
  EXPECT_EQ(w.accel->estimate().cal.A, s.accel->estimate().cal.A);
  EXPECT_EQ(w.mag->estimate().cal.b, s.mag->estimate().cal.b);
  // ... and so is their covariance, the drift model's share included.
  EXPECT_EQ(w.mag->estimate().covariance, s.mag->estimate().covariance);
  EXPECT_EQ(w.accel->estimate().bias_std, s.accel->estimate().bias_std);
  EXPECT_EQ(whole.accepted("imu0", Sensor::mag)->version, second.accepted("imu0", Sensor::mag)->version);
  // The gyro filter resumes with a new interval and stillness window: close, not bit-equal.
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(w.gyro->estimate().bias_dps(i), s.gyro->estimate().bias_dps(i),
                3.0 * w.gyro->estimate().bias_std_dps(i) + 0.01);
  }
  EXPECT_TRUE(s.gyro->covarianceIsPositiveDefinite());
}

TEST_F(ServiceFiles, ACorruptOrIncompatibleStateIsRejectedWithTheReason) {
  const auto steps = scenario(8, 70.0);
  NullSink sink;
  Service svc(ServiceOptions{}, sink);
  for (const auto& st : steps) svc.update("imu0", st.sample);
  const std::string good = encodeState(svc.saveState()).value();
  ASSERT_TRUE(decodeState(good, "s.json").ok());

  // Truncated (a write cut short).
  auto r = decodeState(good.substr(0, good.size() / 2), "s.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("s.json: not valid JSON"), std::string::npos) << r.error();
  // One digit changed: the checksum catches it.
  std::string flipped = good;
  const std::size_t pos = flipped.find("\"weight_sum\":") + 14;
  flipped[pos] = flipped[pos] == '1' ? '2' : '1';
  r = decodeState(flipped, "s.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("checksum mismatch"), std::string::npos) << r.error();
  // Another format version.
  std::string other = good;
  other.replace(other.find("imucal.state/1"), 14, "imucal.state/9");
  r = decodeState(other, "s.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("incompatible version"), std::string::npos) << r.error();
  // A NaN (written as null by JSON, as imucal 0.2 did) with a valid checksum: the field is named,
  // nothing loaded.
  nlohmann::json with_null = nlohmann::json::parse(good);
  with_null["sensors"][0]["accepted"]["mag"]["estimate"]["cal"]["b"][1] = nullptr;
  r = decodeState(withContentChecksum(with_null).dump(), "s.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("sensors[0].accepted.mag.estimate.cal.b[1]: null"), std::string::npos) << r.error();
  ServiceState st;
  // An estimator state that does not hold (T not positive definite) is refused by restore().
  st = svc.saveState();
  st.sensors[0].accel->theta(3) = -1.0;
  auto dec = decodeState(encodeState(st).value(), "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  Service fresh(ServiceOptions{}, sink);
  auto why = fresh.restore(dec.value());
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find("accel estimator"), std::string::npos) << *why;
  // So is a gyro filter whose calibration error covariance is not positive definite.
  st = svc.saveState();
  ASSERT_TRUE(st.sensors[0].gyro.has_value());
  st.sensors[0].gyro->consider = true;
  st.sensors[0].gyro->C_accel = -Mat9::Identity();
  dec = decodeState(encodeState(st).value(), "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  Service fresh_gyro(ServiceOptions{}, sink);
  why = fresh_gyro.restore(dec.value());
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find("gyro filter: calibration error covariances inconsistent"), std::string::npos) << *why;
  // A file from before the consider parameters were saved (no "consider"): read as none. Its
  // checksum is the one the reader reports for the content.
  nlohmann::json older = nlohmann::json::parse(good);
  for (auto& sensor : older["sensors"]) {
    ASSERT_EQ(sensor["estimator"]["gyro"].erase("consider"), 1U);
  }
  dec = decodeState(withContentChecksum(older).dump(), "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  EXPECT_FALSE(dec.value().sensors[0].gyro->consider);
  EXPECT_TRUE(dec.value().sensors[0].gyro->P_xc.isZero(0.0));
  // Settings that differ from the run's.
  ServiceOptions other_opts;
  other_opts.online.mag_radius = 48.0;
  Service other_svc(other_opts, sink);
  why = other_svc.restore(decodeState(good, "s.json").value());
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find("mag radius"), std::string::npos) << *why;
}

/// The state of a service that ran the scenario for two sensors (seconds each).
ServiceState twoSensorState(std::uint64_t seed, double seconds) {
  NullSink sink;
  Service svc(ServiceOptions{}, sink);
  for (const auto& st : scenario(seed, seconds)) {
    svc.update("imu0", st.sample);
    svc.update("imu7", st.sample);
  }
  return svc.saveState();
}

TEST_F(ServiceFiles, TheWriterRefusesANonFiniteNumberNamingTheSensorAndTheFieldAndLeavesTheFileAsItWas) {
  ServiceState st = twoSensorState(12, 40.0);
  ASSERT_EQ(st.sensors.size(), 2U);
  ASSERT_EQ(st.sensors[1].id, "imu7");
  ASSERT_TRUE(st.sensors[1].accel.has_value());
  const fs::path file = dir_ / "state.json";
  ASSERT_FALSE(saveStateFile(file, st).has_value());
  const std::string good = readAll(file);

  // An overflowed power sum (what one 1e80 sample on imucal/raw used to make): JSON would write
  // it as null, and the next start would refuse the file.
  ServiceState bad = st;
  bad.sensors[1].accel->moments[25] = std::numeric_limits<double>::infinity();
  auto enc = encodeState(bad);
  ASSERT_FALSE(enc.ok());
  EXPECT_EQ(enc.error(), "sensors[1] \"imu7\".estimator.accel.moments[25]: inf");
  auto why = saveStateFile(file, bad);
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find(file.string() + ": not saved (the file is left as it was): sensors[1] \"imu7\".estimator.accel.moments[25]: inf"),
            std::string::npos) << *why;
  EXPECT_EQ(readAll(file), good) << "the last good state stays";
  EXPECT_TRUE(entriesStartingWith(dir_, "state.json.tmp").empty());
  ASSERT_TRUE(loadStateFile(file).ok());

  // A NaN in an accepted calibration, a -inf in the settings.
  bad = st;
  bad.sensors[0].accepted[index(Sensor::mag)].est.cal.b(1) = std::nan("");
  EXPECT_EQ(encodeState(bad).error(), "sensors[0] \"imu0\".accepted.mag.estimate.cal.b[1]: nan");
  bad = st;
  bad.settings.gyro_noise_dps = -std::numeric_limits<double>::infinity();
  EXPECT_EQ(encodeState(bad).error(), "settings.gyro_noise_dps: -inf");
  // Ids the reader refuses: empty, not UTF-8 (nlohmann's dump threw, and the process aborted).
  bad = st;
  bad.sensors[1].id.clear();
  EXPECT_EQ(encodeState(bad).error(), "sensors[1].id: empty");
  bad = st;
  bad.sensors[1].id = "bad\xff";
  EXPECT_EQ(encodeState(bad).error(), "sensors[1] \"bad\\xff\".id: not valid UTF-8");
  EXPECT_EQ(readAll(file), good);
}

TEST_F(ServiceFiles, SavesUseATemporaryFileOfTheirOwnAndLeaveNoneBehindWhenTheyFail) {
  const ServiceState st = twoSensorState(13, 20.0);
  const fs::path file = dir_ / "state.json";
  // Something named FILE.tmp (a fixed temporary name of imucal 0.2, here a folder) is no obstacle.
  fs::create_directories(dir_ / "state.json.tmp" / "x");
  auto why = saveStateFile(file, st);
  ASSERT_FALSE(why.has_value()) << *why;
  EXPECT_TRUE(loadStateFile(file).ok());
  EXPECT_EQ(entriesStartingWith(dir_, "state.json.tmp"), std::vector<std::string>{"state.json.tmp"});
  // A rename that fails (FILE is a folder that is not empty): the error, and no temporary left.
  const fs::path folder = dir_ / "busy.json";
  fs::create_directories(folder / "x");
  why = saveStateFile(folder, st);
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find("rename failed"), std::string::npos) << *why;
  EXPECT_TRUE(entriesStartingWith(dir_, "busy.json.tmp").empty());
  // No folder to write in.
  why = saveStateFile(dir_ / "gone" / "s.json", st);
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find("cannot create a temporary file"), std::string::npos) << *why;
}

TEST_F(ServiceFiles, OneProcessAtATimeHoldsAStateFileAndASecondIsToldTheHoldersPid) {
  const std::string file = (dir_ / "state.json").string();
  // Another process holds it (a fork, as a second `imucal run` would be).
  int up[2], down[2];
  ASSERT_EQ(::pipe(up), 0);
  ASSERT_EQ(::pipe(down), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    auto held = StateLock::acquire(file);
    const char ok = held.ok() ? 'y' : 'n';
    (void)!::write(up[1], &ok, 1);
    char c;
    (void)!::read(down[0], &c, 1);  // until the parent has tried
    ::_exit(held.ok() ? 0 : 1);
  }
  char ok = 0;
  ASSERT_EQ(::read(up[0], &ok, 1), 1);
  ASSERT_EQ(ok, 'y');
  auto second = StateLock::acquire(file);
  ASSERT_FALSE(second.ok());
  EXPECT_NE(second.error().find(file + ": in use by another imucal run (pid " + std::to_string(child) + ","),
            std::string::npos) << second.error();
  (void)!::write(down[1], "x", 1);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  for (int fd : {up[0], up[1], down[0], down[1]}) ::close(fd);
  // The holder is gone: the lock is free (the kernel's: no stale lock), and it names this process.
  {
    auto mine = StateLock::acquire(file);
    ASSERT_TRUE(mine.ok()) << mine.error();
    EXPECT_EQ(mine.value().lockPath(), file + ".lock");
    auto again = StateLock::acquire(file);  // another open file description, as another process
    ASSERT_FALSE(again.ok());
    EXPECT_NE(again.error().find("(pid " + std::to_string(::getpid()) + ","), std::string::npos) << again.error();
  }
  EXPECT_TRUE(StateLock::acquire(file).ok()) << "released with the object";
}

/// The scenario's samples; before sample `hold_at` it calls hold() until that returns false
/// (meanwhile it delivers nothing, as a quiet source), at most 20 s of host time.
class ScriptedSource final : public hw::SampleSource {
 public:
  ScriptedSource(std::vector<sim::ScenarioStep> steps, std::size_t break_at, std::function<void()> on_break,
                 std::size_t hold_at, std::function<bool()> hold)
      : steps_(std::move(steps)), break_at_(break_at), on_break_(std::move(on_break)), hold_at_(hold_at),
        hold_(std::move(hold)) {}
  Result<std::optional<Sample>, hw::SourceError> next(std::chrono::milliseconds /*timeout*/) override {
    if (i_ == break_at_ && on_break_) std::exchange(on_break_, nullptr)();
    if (i_ == hold_at_ && hold_) {
      if (held_since_ == std::chrono::steady_clock::time_point{}) held_since_ = std::chrono::steady_clock::now();
      if (std::chrono::steady_clock::now() - held_since_ > std::chrono::seconds(20)) {
        timed_out_ = true;
        i_ = steps_.size();  // ends the run: the test then fails on what it did not see
      } else if (hold_()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        return std::optional<Sample>{};
      } else {
        hold_ = nullptr;
      }
    }
    if (i_ >= steps_.size()) {
      ended_ = true;
      return std::optional<Sample>{};
    }
    return std::optional<Sample>{steps_[i_++].sample};
  }
  void stop() noexcept override {}
  [[nodiscard]] hw::SourceStatus status() const override {
    hw::SourceStatus s;
    s.state = ended_ ? hw::SourceState::ended : hw::SourceState::streaming;
    return s;
  }
  [[nodiscard]] std::uint8_t channels() const override { return steps_.front().sample.present; }
  [[nodiscard]] std::string describe() const override { return "scripted"; }
  bool timed_out_ = false;

 private:
  std::vector<sim::ScenarioStep> steps_;
  std::size_t i_ = 0, break_at_;
  std::function<void()> on_break_;
  std::size_t hold_at_;
  std::function<bool()> hold_;
  bool ended_ = false;
  std::chrono::steady_clock::time_point held_since_{};
};

/// The loop's options for the retry tests: a save as often as possible, retries after 10 ms.
RunLoopOptions retryingOptions(const fs::path& file, std::vector<std::string>& notices) {
  RunLoopOptions lo;
  lo.state_path = file.string();
  lo.save_interval_s = 0.0;
  lo.checkpoint_s = 0.001;
  lo.save_retry_s = 0.01;
  lo.save_retry_max_s = 0.04;
  lo.on_notice = [&notices](const std::string& n) { notices.push_back(n); };
  return lo;
}

std::size_t countContaining(const std::vector<std::string>& v, const std::string& what) {
  return static_cast<std::size_t>(std::count_if(v.begin(), v.end(), [&](const std::string& s) {
    return s.find(what) != std::string::npos;
  }));
}

TEST_F(ServiceFiles, AFailedSaveIsReportedAndRetriedWhileTheLoopGoesOnServing) {
  // The state's folder is replaced by a file mid-run (root can write into a read-only folder, so
  // that would not make the saves fail), then put back once two saves have failed.
  const fs::path folder = dir_ / "state";
  fs::create_directories(folder);
  const fs::path file = folder / "s.json";
  const fs::path away = dir_ / "state.away";
  const auto steps = scenario(14, 60.0);
  std::vector<std::string> notices;
  const RunLoopOptions lo = retryingOptions(file, notices);
  ScriptedSource src(
      steps, 500,
      [&] {
        fs::rename(folder, away);
        std::ofstream(folder.string()) << "not a folder";
      },
      1000,
      [&] {
        // A save already writing when the folder moved fails at its rename instead (and leaves its
        // temporary file in the moved folder): wait for two that found the folder gone.
        if (countContaining(notices, "cannot create a temporary file beside it") < 2) return true;
        fs::remove(folder);
        fs::rename(away, folder);
        return false;
      });
  NullSink sink;
  Service svc(ServiceOptions{}, sink);
  RunStop stop;
  const RunLoopResult res = runSourceLoop(svc, src, lo, stop);
  ASSERT_FALSE(src.timed_out_) << "saves did not fail twice within 20 s";
  ASSERT_TRUE(res.ok) << res.error;
  EXPECT_EQ(res.samples, steps.size()) << "it served on";
  EXPECT_GE(res.failed_saves, 2U);
  EXPECT_EQ(countContaining(notices, "state save failed"), res.failed_saves);
  EXPECT_GE(countContaining(notices, "still serving, next try in"), 2U);
  EXPECT_GE(countContaining(notices, "cannot create a temporary file beside it"), 2U) << notices.front();
  EXPECT_EQ(countContaining(notices, "state saved again to " + file.string()), 1U);
  // The final state is on disk, and no temporary file is left.
  auto loaded = loadStateFile(file);
  ASSERT_TRUE(loaded.ok() && loaded.value().has_value()) << (loaded.ok() ? "missing" : loaded.error());
  EXPECT_EQ(loaded.value()->sensors.at(0).samples, static_cast<std::int64_t>(steps.size()));
  // No temporary file is left, but that of a save caught by the move (it never saw the folder again).
  EXPECT_LE(entriesStartingWith(folder, "s.json.tmp").size(), countContaining(notices, "rename failed"));
}

TEST_F(ServiceFiles, TheLoopStopsAfterTooManyFailedSavesInARowAndAFailedFinalSaveIsAnError) {
  const fs::path folder = dir_ / "state";
  fs::create_directories(folder);
  const fs::path file = folder / "s.json";
  const auto steps = scenario(15, 30.0);
  const auto breakFolder = [&] {
    fs::rename(folder, dir_ / "state.away");
    std::ofstream(folder.string()) << "not a folder";
  };
  {
    // Never repaired: after max_failed_saves failures in a row the loop ends with the error.
    std::vector<std::string> notices;
    RunLoopOptions lo = retryingOptions(file, notices);
    lo.max_failed_saves = 3;
    ScriptedSource src(steps, 200, breakFolder, 200, [] { return true; });
    NullSink sink;
    Service svc(ServiceOptions{}, sink);
    RunStop stop;
    const RunLoopResult res = runSourceLoop(svc, src, lo, stop);
    ASSERT_FALSE(src.timed_out_);
    ASSERT_FALSE(res.ok);
    EXPECT_EQ(res.failed_saves, 3U);
    EXPECT_NE(res.error.find("3 state saves in a row failed; the file keeps the last state saved"), std::string::npos)
        << res.error;
    EXPECT_EQ(countContaining(notices, "state save failed"), 2U) << "the third is the loop's error";
    EXPECT_EQ(res.samples, 200U);
  }
  fs::remove(folder);
  fs::rename(dir_ / "state.away", folder);
  {
    // The folder goes just before the end: the final save fails, and that is the result.
    std::vector<std::string> notices;
    RunLoopOptions lo = retryingOptions(file, notices);
    lo.checkpoint_s = 0.0;
    lo.save_interval_s = 3600.0;
    ScriptedSource src(steps, steps.size(), breakFolder, steps.size() + 1, nullptr);
    NullSink sink;
    Service svc(ServiceOptions{}, sink);
    RunStop stop;
    const RunLoopResult res = runSourceLoop(svc, src, lo, stop);
    ASSERT_FALSE(res.ok);
    EXPECT_NE(res.error.find("cannot create a temporary file beside it"), std::string::npos) << res.error;
    EXPECT_EQ(res.samples, steps.size());
  }
}

TEST(StateFile, TheReaderRefusesHostileDocumentsNamingTheFileAndTheField) {
  ServiceState st = twoSensorState(16, 20.0);
  st.sensors[0].accel->moments[25] = 12345.5;  // a marker to put text in its place
  const std::string good = encodeState(st).value();
  ASSERT_TRUE(decodeState(good, "s.json").ok());
  const auto with = [&](const std::string& marker_text) {
    std::string t = good;
    const std::size_t at = t.find("12345.5");
    EXPECT_NE(at, std::string::npos);
    return t.replace(at, 7, marker_text);
  };
  // A number beyond double range (nlohmann threw out_of_range: SIGABRT).
  for (const char* huge : {"1e999", "-1e999", "1E+400"}) {
    auto r = decodeState(with(huge), "s.json");
    ASSERT_FALSE(r.ok()) << huge;
    EXPECT_NE(r.error().find(std::string("s.json: sensors[0].estimator.accel.moments[25]: ") + huge +
                             " is beyond the range of a double (line 1, column "),
              std::string::npos) << r.error();
  }
  // A tiny one is a number like any other (0): the checksum then fails.
  EXPECT_NE(decodeState(with("1e-999"), "s.json").error().find("checksum mismatch"), std::string::npos);
  // 100 000 levels of nesting (SIGSEGV in the copy for the checksum): refused before parsing.
  const std::string head = "{\"format\":\"imucal.state/1\",\"checksum\":\"fnv1a64:0\",\"x\":";
  const std::string deep = head + std::string(100000, '[') + std::string(100000, ']') + "}";
  auto r = decodeState(deep, "s.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("s.json: x[0][0]"), std::string::npos) << r.error().substr(0, 300);
  EXPECT_LT(r.error().size(), 250U) << "a deep path is shortened";
  // The 64th '[' opens the 65th level (the document's object is the first).
  EXPECT_NE(r.error().find("[0]: nested deeper than 64 levels (line 1, column " + std::to_string(head.size() + 64) + ")"),
            std::string::npos)
      << r.error().substr(0, 300);
  // Brackets inside strings are not nesting.
  EXPECT_FALSE(jsonTextProblem("{\"a\":\"" + std::string(1000, '[') + "\\\"\"}", 1000000).has_value());
  // Wrong types, with a valid checksum: named, never an exception.
  nlohmann::json doc = nlohmann::json::parse(good);
  for (const auto& [path, value, expect] : std::vector<std::tuple<std::string, nlohmann::json, std::string>>{
           {"/sensors/0/samples", "many", "sensors[0].samples: not an integer"},
           {"/sensors/0/id", 7, "sensors[0].id: not a string"},
           {"/sensors/1/estimator/accel/moments", nlohmann::json::object(), "sensors[1].estimator.accel.moments: not an array"},
           {"/sensors", nlohmann::json::object(), "sensors: not an array"},
           {"/settings", nlohmann::json::array(), "settings: not an object"},
           {"/sensors/0/accepted/gyro/version", -3, "sensors[0].accepted.gyro.version: negative"},
           {"/sensors/0/estimator/accel/counters/solves", 1.5, "sensors[0].estimator.accel.counters.solves: not an integer"},
           {"/sensors/0/estimator/accel/ring_head", 18446744073709551615ULL, "sensors[0].estimator.accel.ring_head: out of range"}}) {
    nlohmann::json odd = doc;
    odd[nlohmann::json::json_pointer(path)] = value;
    r = decodeState(withContentChecksum(odd).dump(), "s.json");
    ASSERT_FALSE(r.ok()) << path;
    EXPECT_NE(r.error().find("s.json: " + expect), std::string::npos) << r.error();
  }
  // Truncated anywhere: refused.
  for (std::size_t cut : {std::size_t{1}, std::size_t{100}, good.size() / 3, good.size() - 3}) {
    r = decodeState(good.substr(0, cut), "s.json");
    ASSERT_FALSE(r.ok()) << cut;
    EXPECT_NE(r.error().find("s.json: not valid JSON (truncated or corrupt?)"), std::string::npos) << r.error();
  }
  // Ill-formed UTF-8 in a string: refused by the parser, and the byte is shown escaped.
  std::string utf = good;
  utf.replace(utf.find("\"imu7\""), 6, "\"imu\xff\"");
  r = decodeState(utf, "s.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("s.json: not valid JSON (truncated or corrupt?): "), std::string::npos) << r.error();
  EXPECT_NE(r.error().find("ill-formed UTF-8"), std::string::npos) << r.error();
  EXPECT_EQ(r.error().find('\xff'), std::string::npos) << "no raw input byte in the message";
}

TEST_F(ServiceFiles, AStateFileLargerThanTheBoundIsRefusedWithoutReadingIt) {
  // A sparse file of 300 MiB (no disk space used).
  const fs::path file = dir_ / "huge.json";
  std::ofstream(file.string()) << "{";
  fs::resize_file(file, std::uintmax_t{300} << 20);
  auto r = loadStateFile(file.string());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), file.string() + ": 300.0 MiB is more than the 256.0 MiB such a file may have (not one of imucal's files?)");
  // The same bound on text in memory.
  EXPECT_EQ(jsonTextProblem(std::string(2000, ' '), 1000).value_or(""), "2000 bytes is more than the 1000 bytes such a file may have");
}

TEST(StateFile, NamesTheImucalThatWroteItAndLoadsFilesWithoutOne) {
  const std::string text = encodeState(ServiceState{}).value();
  const nlohmann::json doc = nlohmann::json::parse(text);
  EXPECT_EQ(doc.at("writer"), kVersionText);
  auto dec = decodeState(text, "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  EXPECT_EQ(dec.value().writer, kVersionText);
  // A file of imucal 0.1 has no writer: it loads, with an empty one.
  nlohmann::json older = doc;
  older.erase("writer");
  dec = decodeState(withContentChecksum(older).dump(), "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  EXPECT_EQ(dec.value().writer, "");
  // A writer that is not a short text is refused and named.
  for (const nlohmann::json& bad : {nlohmann::json(42), nlohmann::json(std::string(kMaxWriterLength + 1, 'w'))}) {
    nlohmann::json odd = doc;
    odd["writer"] = bad;
    dec = decodeState(withContentChecksum(odd).dump(), "s.json");
    ASSERT_FALSE(dec.ok());
    EXPECT_NE(dec.error().find("s.json: writer: must be a text"), std::string::npos) << dec.error();
  }
}

TEST(StateFile, KeepsTheStartWindowAndTheGyroRangeCounterAndLoadsFilesWithoutThem) {
  // 20 samples: the ellipsoids still hold their start window (issue 17, robust start).
  const auto steps = scenario(9, 100.0);
  NullSink sink;
  Service early(ServiceOptions{}, sink);
  for (std::size_t i = 0; i < 20; ++i) early.update("imu0", steps[i].sample);
  const ServiceState st = early.saveState();
  ASSERT_EQ(st.sensors.at(0).accel->start.size(), 20U);
  auto dec = decodeState(encodeState(st).value(), "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  ASSERT_EQ(dec.value().sensors.at(0).accel->start.size(), 20U);
  EXPECT_EQ(dec.value().sensors.at(0).accel->start[7], st.sensors.at(0).accel->start[7]);
  Service resumed(ServiceOptions{}, sink);
  ASSERT_FALSE(resumed.restore(dec.value()).has_value());
  // The gyro filter's counters carry rejected_range (16); a file with the first 15 and no
  // "start" (written before both) loads with them empty.
  Service late(ServiceOptions{}, sink);
  for (const auto& step : steps) late.update("imu0", step.sample);
  ServiceState lst = late.saveState();
  ASSERT_TRUE(lst.sensors.at(0).gyro.has_value());
  lst.sensors.at(0).gyro->counters.rejected_range = 3;
  const std::string text = encodeState(lst).value();
  dec = decodeState(text, "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  EXPECT_EQ(dec.value().sensors.at(0).gyro->counters.rejected_range, 3);
  nlohmann::json older = nlohmann::json::parse(text);
  for (auto& sensor : older["sensors"]) {
    ASSERT_EQ(sensor["estimator"]["accel"].erase("start"), 1U);
    ASSERT_EQ(sensor["estimator"]["mag"].erase("start"), 1U);
    auto& c = sensor["estimator"]["gyro"]["counters"];
    ASSERT_EQ(c.size(), 16U);
    c.erase(15);
  }
  dec = decodeState(withContentChecksum(older).dump(), "s.json");
  ASSERT_TRUE(dec.ok()) << dec.error();
  EXPECT_TRUE(dec.value().sensors.at(0).accel->start.empty());
  EXPECT_EQ(dec.value().sensors.at(0).gyro->counters.rejected_range, 0);
  EXPECT_EQ(dec.value().sensors.at(0).gyro->counters.attitude_resets, lst.sensors.at(0).gyro->counters.attitude_resets);
  Service old_file(ServiceOptions{}, sink);
  EXPECT_FALSE(old_file.restore(dec.value()).has_value());
}

TEST(StateFile, EncodingIsARoundTrip) {
  const auto steps = scenario(9, 100.0);
  NullSink sink;
  Service svc(ServiceOptions{}, sink);
  for (const auto& st : steps) svc.update("imu0", st.sample);
  const std::string a = encodeState(svc.saveState()).value();
  auto d = decodeState(a, "x");
  ASSERT_TRUE(d.ok()) << d.error();
  EXPECT_EQ(encodeState(d.value()).value(), a);
}

// --- restarts are events (issue 18, item 2) ----------------------------------------------------

/// 120 s of smooth tumbling at 50 Hz, then the hard iron steps by `step_uT` (in one sample) and
/// the tumble goes on for `after_s` s: the mag estimator must restart.
std::vector<sim::ScenarioStep> hardIronStep(std::uint64_t seed, const Vec3& step_uT, double after_s) {
  sim::ScenarioOptions so;
  so.base.seed = seed;
  so.base.rate_hz = 50.0;
  so.segments = {sim::Segment::tumble(120.0), sim::Segment::tumble(after_s)};
  so.hard_iron_drift = sim::HardIronDrift{120.0, 0.02, step_uT};
  auto gen = sim::ScenarioGenerator::create(so);
  EXPECT_TRUE(gen.ok()) << gen.error();
  sim::ScenarioGenerator g = std::move(gen).value();
  std::vector<sim::ScenarioStep> out;
  while (!g.done()) out.push_back(g.next());
  return out;
}

/// Keeps every mag status and params update.
class RestartSink final : public ServiceSink {
 public:
  struct Status {
    std::int64_t stamp_ns = 0;
    OnlineState state = OnlineState::collecting;
    std::uint64_t restarts = 0;
    std::optional<RestartEvent> last;
  };
  void onParams(const ParamsUpdate& p) override {
    if (p.kind == Sensor::mag) params.push_back(*p.accepted);
  }
  void onStatus(const StatusUpdate& s) override {
    if (s.kind != Sensor::mag) return;
    Status x{s.estimate->stamp_ns, s.state, s.restarts, std::nullopt};
    if (s.last_restart != nullptr) x.last = *s.last_restart;
    status.push_back(std::move(x));
  }
  void onCorrected(std::string_view, const CorrectedSample&) override {}
  std::vector<Accepted> params;
  std::vector<Status> status;
};

TEST(ServiceRestarts, AHardIronStepIsReportedAtOnceWithItsReasonAndTheOldCalibrationStaysPublishedUntilANewOnePasses) {
  const Vec3 step(15.0, -10.0, 8.0);  // [µT]: 0.41 of the 47.6 µT field
  const auto steps = hardIronStep(41, step, 150.0);
  RestartSink sink;
  std::vector<std::string> notices;
  ServiceOptions o;
  o.on_notice = [&notices](const std::string& n) { notices.push_back(n); };
  Service svc(o, sink);
  std::optional<Accepted> before;  // the accepted mag just before the restart
  std::optional<std::int64_t> restart_t;
  std::int64_t reaccepted_t = -1;
  std::size_t held = 0;  // samples after the restart on which the old calibration was checked
  for (const auto& st : steps) {
    // The accepted mag just before the restart: a change alarm is confirmed on the samples that
    // follow it (OnlineEllipsoidOptions::change_confirm), so a solve between the step and the
    // restart may still be accepted.
    std::optional<Accepted> last;
    if (const Accepted* a = svc.accepted("imu0", Sensor::mag)) last = *a;
    svc.update("imu0", st.sample);
    const OnlineEllipsoid& mag = *svc.pipeline("imu0")->run().mag;
    if (!restart_t && mag.counters().restarts > 0) {
      restart_t = mag.lastRestart()->t_ns;
      before = last;
    }
    const Accepted& a = *svc.accepted("imu0", Sensor::mag);
    if (restart_t && reaccepted_t < 0) {
      if (a.current) {
        reaccepted_t = st.sample.t_ns;
      } else {
        // Until a new one passes: the old calibration, in use and published, marked not current.
        ++held;
        ASSERT_TRUE(a.valid);
        ASSERT_EQ(a.est.cal.b, before->est.cal.b) << "t = " << st.sample.t_ns;
        ASSERT_EQ(a.est.cal.A, before->est.cal.A);
        ASSERT_EQ(a.version, before->version + 1) << "one new version: not current";
      }
    }
  }
  ASSERT_TRUE(before && before->valid && before->current) << "mag not accepted before the step";
  EXPECT_LT((before->est.cal.b - steps.front().mag_bias_uT).cwiseAbs().maxCoeff(), 1.0);
  ASSERT_TRUE(restart_t.has_value()) << "the step did not restart the mag estimator";
  EXPECT_GE(*restart_t, 120'000'000'000);
  EXPECT_LT(*restart_t, 135'000'000'000);
  const OnlineEllipsoid& mag = *svc.pipeline("imu0")->run().mag;
  const RestartEvent& first = [&]() -> const RestartEvent& {
    for (const auto& x : sink.status) {
      if (x.restarts > 0) return *x.last;
    }
    return *mag.lastRestart();
  }();
  // Status: the first one that counts a restart is sent on the restart's own sample.
  const auto st = std::find_if(sink.status.begin(), sink.status.end(), [](const auto& x) { return x.restarts > 0; });
  ASSERT_NE(st, sink.status.end());
  EXPECT_EQ(st->restarts, 1U);
  ASSERT_TRUE(st->last.has_value());
  EXPECT_EQ(st->stamp_ns, *restart_t) << "reported at the next period, not at once";
  EXPECT_EQ(st->last->t_ns, *restart_t);
  EXPECT_FALSE(first.reason.empty());
  EXPECT_TRUE(first.cause == RestartCause::gate_run || first.cause == RestartCause::change) << name(first.cause);
  EXPECT_NE(st->state, OnlineState::calibrated);
  // Counted in the summary, as the estimator counts them.
  const SensorSummary sum = svc.summary().at(0);
  EXPECT_EQ(sum.restarts[index(Sensor::mag)], mag.counters().restarts);
  EXPECT_EQ(sum.restarts[index(Sensor::accel)], 0U);
  ASSERT_TRUE(sum.last_restart[index(Sensor::mag)].has_value());
  EXPECT_EQ(sum.last_restart[index(Sensor::mag)]->t_ns, mag.lastRestart()->t_ns);
  // A notice names the sensor, the kind, the time, the cause and the reason.
  char t[32];
  std::snprintf(t, sizeof t, "%.3f", static_cast<double>(*restart_t) * 1e-9);
  const std::string expect = std::string("sensor 'imu0' mag: the estimator restarted at t = ") + t + " s (" +
                             name(first.cause) + "): " + first.reason;
  ASSERT_FALSE(notices.empty());
  EXPECT_EQ(notices.front().rfind(expect, 0), 0U) << notices.front() << "\nexpected: " << expect;
  EXPECT_NE(notices.front().find("stays in use"), std::string::npos) << notices.front();
  // The old calibration stayed published until the new one passed, which fits the new hard iron.
  EXPECT_GT(held, 0U);
  ASSERT_GT(reaccepted_t, 0) << "mag not accepted again in the 150 s after the step";
  const Accepted& now = *svc.accepted("imu0", Sensor::mag);
  const Vec3 b_true = steps.back().mag_bias_uT;
  EXPECT_LT((b_true - (steps.front().mag_bias_uT + step)).norm(), 1e-9);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(now.est.cal.b(i) - b_true(i)), 5.0 * now.est.cal.b_std(i) + 0.05) << "axis " << i;
  }
  // Versions only move forward, one at a time; each published one is the service's then.
  ASSERT_GE(sink.params.size(), 3U);
  for (std::size_t i = 1; i < sink.params.size(); ++i) {
    EXPECT_EQ(sink.params[i].version, sink.params[i - 1].version + 1) << i;
  }
  const auto not_current = std::find_if(sink.params.begin(), sink.params.end(), [](const Accepted& a) { return !a.current; });
  ASSERT_NE(not_current, sink.params.end());
  EXPECT_EQ(not_current->est.cal.b, before->est.cal.b) << "the not-current version is the old calibration";
}

TEST(ServiceRestarts, AStateFileSavedWhileAChangeIsBeingConfirmedContinuesExactlyAsTheUninterruptedService) {
  // The change confirmation (OnlineEllipsoidOptions::change_confirm) pending at the save is in the
  // file ("change_check"): the restored service confirms the same restart at the same sample.
  const auto steps = hardIronStep(43, Vec3(15.0, -10.0, 8.0), 20.0);
  NullSink null;
  Service svc(ServiceOptions{}, null);
  std::size_t at = 0;
  for (; at < steps.size(); ++at) {
    svc.update("imu0", steps[at].sample);
    if (steps[at].sample.t_ns < 120'000'000'000) continue;  // the step is at 120 s
    const OnlineEllipsoidState m = svc.pipeline("imu0")->run().mag->saveState();
    if (m.change_suspect_t_ns && m.change_window.size() >= 20) break;  // the window's noise sums hold data
  }
  ASSERT_LT(at, steps.size()) << "no change check was pending after the step";
  const std::string text = encodeState(svc.saveState()).value();
  ASSERT_NE(text.find("\"change_check\""), std::string::npos);
  auto loaded = decodeState(text, "s.json");
  ASSERT_TRUE(loaded.ok()) << loaded.error();
  Service again(ServiceOptions{}, null);
  ASSERT_FALSE(again.restore(loaded.value()).has_value());
  const auto fit = svc.pipeline("imu0")->run().mag->saveState().change_fit;
  EXPECT_GT(fit[0], 0.0);
  EXPECT_EQ(again.pipeline("imu0")->run().mag->saveState().change_fit, fit) << "the window's noise sums (\"fit\")";
  for (std::size_t i = at + 1; i < steps.size(); ++i) {
    svc.update("imu0", steps[i].sample);
    again.update("imu0", steps[i].sample);
  }
  const OnlineEllipsoid& a = *svc.pipeline("imu0")->run().mag;
  const OnlineEllipsoid& b = *again.pipeline("imu0")->run().mag;
  ASSERT_GT(a.counters().restarts, 0U) << "the step did not restart the mag estimator";
  EXPECT_EQ(b.counters().restarts, a.counters().restarts);
  ASSERT_TRUE(b.lastRestart().has_value());
  EXPECT_EQ(b.lastRestart()->t_ns, a.lastRestart()->t_ns);
  EXPECT_EQ(b.lastRestart()->reason, a.lastRestart()->reason);
  EXPECT_EQ(b.estimate().cal.b, a.estimate().cal.b);
  EXPECT_EQ(b.counters().applied, a.counters().applied);
}

TEST(ServiceRestarts, TheStateFileKeepsTheLatestRestartSoARestartedServiceStillReportsIt) {
  const auto steps = hardIronStep(42, Vec3(15.0, -10.0, 8.0), 20.0);
  NullSink null;
  Service svc(ServiceOptions{}, null);
  for (const auto& st : steps) svc.update("imu0", st.sample);
  const OnlineEllipsoid& mag = *svc.pipeline("imu0")->run().mag;
  ASSERT_GT(mag.counters().restarts, 0U);
  const RestartEvent want = *mag.lastRestart();
  const std::string text = encodeState(svc.saveState()).value();
  auto loaded = decodeState(text, "s.json");
  ASSERT_TRUE(loaded.ok()) << loaded.error();
  ASSERT_TRUE(loaded.value().sensors.at(0).mag->last_restart.has_value());
  EXPECT_FALSE(loaded.value().sensors.at(0).accel->last_restart.has_value());
  RestartSink sink;
  Service again(ServiceOptions{}, sink);
  ASSERT_FALSE(again.restore(loaded.value()).has_value());
  const auto sum = again.summary().at(0);
  ASSERT_TRUE(sum.last_restart[index(Sensor::mag)].has_value());
  const RestartEvent& got = *sum.last_restart[index(Sensor::mag)];
  EXPECT_EQ(got.t_ns, want.t_ns);
  EXPECT_EQ(got.cause, want.cause);
  EXPECT_EQ(got.reason, want.reason);
  EXPECT_EQ(sum.restarts[index(Sensor::mag)], mag.counters().restarts);
  // Its first status after the restore reports it too.
  Sample next = steps.back().sample;
  next.t_ns += 20'000'000;
  again.update("imu0", next);
  ASSERT_FALSE(sink.status.empty());
  ASSERT_TRUE(sink.status.front().last.has_value());
  EXPECT_EQ(sink.status.front().last->reason, want.reason);
  EXPECT_EQ(sink.status.front().restarts, mag.counters().restarts);

  // What is read is checked, with the file and the field named.
  const nlohmann::json doc = nlohmann::json::parse(text);
  const auto refused = [&](const std::string& ptr, const nlohmann::json& v) {
    nlohmann::json d = doc;
    d[nlohmann::json::json_pointer(ptr)] = v;
    auto r = decodeState(withContentChecksum(d).dump(), "s.json");
    return r.ok() ? std::string("loaded") : r.error();
  };
  const std::string at = "s.json: sensors[0].estimator.mag.last_restart.";
  EXPECT_NE(refused("/sensors/0/estimator/mag/last_restart/reason", "clear \x1b[2J the screen").find(at + "reason: not valid UTF-8"),
            std::string::npos);
  EXPECT_NE(refused("/sensors/0/estimator/mag/last_restart/reason", std::string(2000, 'x')).find(at + "reason: longer than 1024 bytes"),
            std::string::npos);
  EXPECT_NE(refused("/sensors/0/estimator/mag/last_restart/cause", "magic").find(at + "cause: unknown cause 'magic'"),
            std::string::npos);
  EXPECT_NE(refused("/sensors/0/estimator/mag/last_restart/t_ns", 1.5).find(at + "t_ns: not an integer"), std::string::npos);
  EXPECT_NE(refused("/sensors/0/estimator/mag/counters/restarts", 0).find("s.json: sensors[0].estimator.mag.last_restart: a restart, but counters.restarts is 0"),
            std::string::npos);
  // A file written before restarts were events (no last_restart) loads, without one.
  nlohmann::json old = doc;
  old["sensors"][0]["estimator"]["mag"].erase("last_restart");
  auto o = decodeState(withContentChecksum(old).dump(), "s.json");
  ASSERT_TRUE(o.ok()) << o.error();
  EXPECT_FALSE(o.value().sensors.at(0).mag->last_restart.has_value());
  // The writer refuses what the reader would (a saved file always loads).
  ServiceState bad = svc.saveState();
  bad.sensors.at(0).mag->last_restart->reason = "a\nb";
  auto e = encodeState(bad);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().find("sensors[0] \"imu0\".estimator.mag.last_restart.reason: not valid UTF-8"), std::string::npos) << e.error();
}

}  // namespace
}  // namespace imucal::service

namespace {

using SpanClock = imucal::service::SpanClock;
using std::chrono::milliseconds;

TEST(SpanClock, SampleTimeWhileSamplesComeHostTimeWhileTheSourceIsQuiet) {
  const SpanClock::Clock::time_point t0{};  // any origin: only differences count
  SpanClock c(t0);
  // The wait for the first sample counts only while there is none.
  EXPECT_EQ(c.spanNs(t0 + milliseconds(700)), 700'000'000);
  c.sample(t0 + milliseconds(700), 5'000'000'000);  // stamps from 5 s on
  EXPECT_EQ(c.spanNs(t0 + milliseconds(700)), 0);
  // At --speed max the stamps run ahead of host time: the span is theirs.
  c.sample(t0 + milliseconds(701), 7'000'000'000);
  EXPECT_EQ(c.spanNs(t0 + milliseconds(701)), 2'000'000'000);
  // Quiet for 3 s: they count on top of the last sample's span.
  EXPECT_EQ(c.spanNs(t0 + milliseconds(3701)), 5'000'000'000);
  // A later sample brings back its own span.
  c.sample(t0 + milliseconds(3701), 7'500'000'000);
  EXPECT_EQ(c.spanNs(t0 + milliseconds(3701)), 2'500'000'000);
}

TEST(SpanClock, StampsAtTheInt64LimitsSaturateInsteadOfWrapping) {
  // Issue 17: stamps near ±9.2e18 ns (a corrupt file, a hostile peer) overflowed the span's and
  // the run loop's differences (undefined behaviour; in practice a wrapped, negative span that
  // --duration never reached).
  const auto t0 = SpanClock::Clock::now();
  SpanClock c(t0);
  c.sample(t0, std::numeric_limits<std::int64_t>::min() + 1);
  c.sample(t0, std::numeric_limits<std::int64_t>::max());
  EXPECT_EQ(c.spanNs(t0), std::numeric_limits<std::int64_t>::max());
  EXPECT_EQ(c.spanNs(t0 + std::chrono::seconds(1)), std::numeric_limits<std::int64_t>::max());
  EXPECT_EQ(imucal::service::saturatingSub(std::numeric_limits<std::int64_t>::min(), 1), std::numeric_limits<std::int64_t>::min());
  EXPECT_EQ(imucal::service::saturatingSub(5, 7), -2);
}

TEST(SpanClock, WithoutStampsTheSpanIsHostTimeFromTheFirstSample) {
  const SpanClock::Clock::time_point t0{};
  SpanClock c(t0);
  c.sample(t0 + milliseconds(200), std::nullopt);
  c.sample(t0 + milliseconds(1200), std::nullopt);
  EXPECT_EQ(c.spanNs(t0 + milliseconds(1200)), 1'000'000'000);
  EXPECT_EQ(c.spanNs(t0 + milliseconds(1700)), 1'500'000'000);
}

}  // namespace
