// The online ellipsoids on real hand-held recordings (issue 18, item 1), and the words of a
// refusal. Real data: ../shared/data/real (README there); each test skips when it is absent.
//
// Acceptance, as bench/study_real_data measures it for every file (docs/real-data.md): the first
// half of a log through the online estimators (runOnline), the batch MLE on the same half, both
// applied to the second half. Where the MLE is determinate and validates better than raw, the
// online estimate must be accepted (state calibrated) with a held-out norm std within 5 % of the
// MLE's. The three recordings below were refused before the change detector confirmed its alarms
// (commit a73fce1): a CUSUM alarm on a stretch of correlated residuals restarted the estimator,
// which then ended with too little coverage.
#include <imucal/estimator/online_ellipsoid.hpp>
#include <imucal/estimator/online_pipeline.hpp>

#include <gtest/gtest.h>

#include <imucal/estimator/ellipsoid.hpp>
#include <imucal/estimator/statistics.hpp>
#include <imucal/hardware/sample_file.hpp>

#include <cmath>
#include <cstdint>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "jayala_reader.hpp"
#include "real_data.hpp"

namespace imucal {
namespace {

/// Halves the log, runs the online estimators on the first half and checks the acceptance of
/// `sensor` against the MLE of the same half on the second.
void expectAcceptedNearMle(std::span<const Sample> log, Sensor sensor, const std::string& what) {
  const std::size_t half = log.size() / 2;
  const auto train = log.first(half);
  const auto valid = log.subspan(half);
  std::vector<Vec3> m;
  std::vector<Vec3> mv;
  for (const Sample& s : train) m.push_back(s.vec(sensor));
  for (const Sample& s : valid) mv.push_back(s.vec(sensor));
  const auto mle = fitEllipsoid(m, EllipsoidMethod::mle);
  ASSERT_TRUE(mle.ok()) << what << ": " << mle.error().message;
  const double mle_std = normStats(mv, mle.value().cal).std;
  const NormStats raw = normStats(mv);
  ASSERT_LT(mle_std / normStats(mv, mle.value().cal).mean, raw.std / raw.mean)
      << what << ": the MLE does not validate better than raw, so nothing is required";
  const OnlineRun run = runOnline(train, OnlineSettings{});
  const auto& est = sensor == Sensor::accel ? run.accel : run.mag;
  ASSERT_TRUE(est.has_value());
  const OnlineEstimate& e = est->estimate();
  ASSERT_EQ(e.state, OnlineState::calibrated)
      << what << ": refused: " << e.reason << " (coverage " << e.coverage << ", " << e.samples << " samples, "
      << est->counters().restarts << " restarts"
      << (est->lastRestart() ? ", the last: " + est->lastRestart()->reason : std::string()) << ")";
  const double online_std = normStats(mv, e.cal).std;
  EXPECT_LE(online_std, 1.05 * mle_std) << what << ": held-out norm std " << online_std << " against the MLE's "
                                        << mle_std;
}

TEST(OnlineEllipsoidRealData, JayalaAccelAndMagAreAcceptedWithinFivePercentOfTheMle) {
  IMUCAL_REAL_DATA_OR_SKIP(dir, "mpu9250-jayala-2020");
  std::string error;
  const std::optional<std::vector<Sample>> read = test::readJayala(dir, error);
  ASSERT_TRUE(read.has_value()) << error;
  const std::vector<Sample>& log = *read;
  ASSERT_EQ(log.size(), 36920U);  // README: 36 920 rows, none saturated
  expectAcceptedNearMle(log, Sensor::accel, "jayala accel");
  expectAcceptedNearMle(log, Sensor::mag, "jayala mag");
}

TEST(OnlineEllipsoidRealData, CkexplorerAccMagLogMagIsAcceptedWithinFivePercentOfTheMle) {
  IMUCAL_REAL_DATA_OR_SKIP(file, "ext-ckexplorer-2023/acc_mag_log.csv");
  auto log = hw::readSampleCsv(file, hw::CsvOptions{});
  ASSERT_TRUE(log.ok()) << log.error().message;
  ASSERT_EQ(log.value().samples.size(), 12000U);
  expectAcceptedNearMle(log.value().samples, Sensor::mag, "ckexplorer acc_mag_log mag");
}

// --- the words of a refusal ---------------------------------------------------------------------

TEST(OnlineEllipsoidRefusal, APartialTumbleThatNeverPointsAlongMinusXSaysSo) {
  // A simulated accelerometer (σ = 1 %, a lab-like D and b) turned smoothly about every axis but
  // never with its x axis below 0.2 g along gravity: the corrected directions never reach the −x
  // face of the direction cube. The estimator must refuse, and its reason must name −x.
  std::mt19937_64 rng(18);
  std::normal_distribution<double> n01;
  Mat3 D;
  D << 1.03, 0.01, -0.02, 0.01, 0.97, 0.015, -0.02, 0.015, 1.01;
  const Vec3 b(0.04, -0.03, 0.02);
  OnlineEllipsoid est{OnlineEllipsoidOptions{}};
  Vec3 u = Vec3(1.0, 0.3, 0.2).normalized();
  Vec3 w = Vec3(0.0, 0.7, 0.7);  // rotation axis, wandering [1]
  for (int i = 0; i < 6000; ++i) {
    w += 0.05 * Vec3(n01(rng), n01(rng), n01(rng));
    w.normalize();
    // 2° a sample about the wandering axis, turned back at the boundary x = 0.2.
    Vec3 next = Eigen::AngleAxisd(2.0 * M_PI / 180.0, w) * u;
    if (next.x() < 0.2) next = Eigen::AngleAxisd(-2.0 * M_PI / 180.0, w) * u;
    if (next.x() < 0.2) next = (u + Vec3(0.05, 0, 0)).normalized();
    u = next.normalized();
    const Vec3 m = D * u + b + 0.01 * Vec3(n01(rng), n01(rng), n01(rng));
    (void)est.update(m, static_cast<std::int64_t>(i) * 20'000'000);
  }
  (void)est.solve();
  const OnlineEstimate& e = est.estimate();
  ASSERT_NE(e.state, OnlineState::calibrated) << "coverage " << e.coverage;
  EXPECT_NE(e.reason.find("−x never reached"), std::string::npos) << e.reason;
  ::testing::Test::RecordProperty("reason", e.reason);
  EXPECT_EQ(e.reason.find("+x never reached"), std::string::npos) << e.reason;
}

}  // namespace
}  // namespace imucal
