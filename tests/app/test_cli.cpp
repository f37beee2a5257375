// End-to-end specifications of the imucal command line (issue 2: "Sample files", "The command",
// "Acceptance"). Every test runs the built executable as a child process, capturing its exit code,
// stdout and stderr, in a folder of its own under the system temp directory (unique per test and
// process, since ctest runs the tests in parallel), and removes that folder afterwards.
//
// Noise model of the simulated lab case (simulation/tumble.hpp): m = D·v_b + b + n with
// n ~ N(0, σ² I), σ = 0.05·|v|: 0.05 g for the accelerometer, 0.05·|field| µT for the magnetometer
// with the NED field [22.770, 5.329, 41.510] µT. Tolerances below are derived from σ and N.
#include <gtest/gtest.h>

#include <imucal/hardware/sample_csv.hpp>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cli_harness.hpp"
#include "eigen_near.hpp"
#include "real_data.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using RunResult = imucal::test::Finished;
using imucal::test::readFile;
using imucal::test::writeFile;

// The simulator's noise: 5 % of |v| (simulation/tumble.hpp).
constexpr double kNoiseFraction = 0.05;
constexpr double kAccelSigma_g = kNoiseFraction * 1.0;
const double kFieldNorm_uT = Vec3(22.770, 5.329, 41.510).norm();  // 47.644 µT
const double kMagSigma_uT = kNoiseFraction * kFieldNorm_uT;

Mat3 mat3(const Json& j) {
  Mat3 m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      m(r, c) = j.at(static_cast<std::size_t>(r)).at(static_cast<std::size_t>(c)).get<double>();
    }
  }
  return m;
}

Vec3 vec3(const Json& j) {
  return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()};
}

/// Largest per-element |actual − expected| / |expected|.
template <class A, class B>
double maxElementwiseRelativeError(const Eigen::MatrixBase<A>& actual,
                                   const Eigen::MatrixBase<B>& expected) {
  return ((actual - expected).array().abs() / expected.array().abs()).maxCoeff();
}

/// |actual − expected|_max / |expected|_max: the error relative to the largest element.
template <class A, class B>
double relativeToLargest(const Eigen::MatrixBase<A>& actual, const Eigen::MatrixBase<B>& expected) {
  return (actual - expected).template lpNorm<Eigen::Infinity>() /
         expected.template lpNorm<Eigen::Infinity>();
}

class Cli : public imucal::test::CliTest {
 protected:
  /// `imucal simulate --case c --samples n --seed s --out f [extra...]`, which must succeed.
  void simulate(const std::string& scenario, std::size_t n, std::uint64_t seed, const fs::path& out,
                std::vector<std::string> extra = {}) {
    std::vector<std::string> args{"simulate",    "--case", scenario, "--samples",
                                  std::to_string(n), "--seed", std::to_string(seed),
                                  "--out",       out.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const RunResult r = run(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }

  /// Runs a command that must succeed and print JSON; returns the parsed document.
  Json runJson(const std::vector<std::string>& args) { return runJsonAs<Json>(args); }
};

/// Copies the comment and header lines of `src` and then its data rows [first, first + count).
void writeRows(const fs::path& src, const fs::path& dst, std::size_t first, std::size_t count) {
  std::ifstream in(src);
  std::ofstream out(dst, std::ios::trunc);
  std::string line;
  bool header_seen = false;
  std::size_t row = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '#') {
      out << line << '\n';
    } else if (!header_seen) {
      out << line << '\n';
      header_seen = true;
    } else {
      if (row >= first && row < first + count) out << line << '\n';
      ++row;
    }
  }
}

/// The samples of a file written by `imucal simulate` (engineering units).
std::vector<imucal::Sample> readSamples(const fs::path& p) {
  imucal::hw::CsvOptions o;
  o.scale.accel_range_g = 16;  // as the app reads engineering units: no clipping below ±16 g
  o.scale.gyro_range_dps = 2000;
  auto log = imucal::hw::readSampleCsv(p, o);
  EXPECT_TRUE(log.ok()) << p;
  return log ? log.value().samples : std::vector<imucal::Sample>{};
}

/// N unit vectors uniform on the cap of half-angle `half_angle_deg` about +z, plus N(0, σ² I)
/// noise, as an ax,ay,az file (a sensor that was barely turned).
void writeCap(const fs::path& p, std::size_t n, double half_angle_deg, double sigma,
              std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  const double cmin = std::cos(half_angle_deg * 3.14159265358979323846 / 180.0);
  std::ofstream out(p, std::ios::trunc);
  out.precision(9);
  out << "ax,ay,az\n";
  for (std::size_t i = 0; i < n; ++i) {
    const double c = cmin + (1.0 - cmin) * u(rng);
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
    const double phi = 2.0 * 3.14159265358979323846 * u(rng);
    out << s * std::cos(phi) + sigma * g(rng) << ',' << s * std::sin(phi) + sigma * g(rng) << ','
        << c + sigma * g(rng) << '\n';
  }
}

// ------------------------------------------------------------------------------------------------
// 1. The lab acceptance fixture: the xzhou magnetometer tumble, raw AK8963 counts × 0.15 µT.

using CliLabFixture = Cli;

const std::vector<std::string> kLabFixtureArgs{"--columns", "mx,my,mz", "--units", "raw",
                                               "--method",  "lab"};

TEST_F(CliLabFixture, LabMethodReproducesTheLabsAtildeAndBtildeTo1e8PerElement) {
  IMUCAL_REAL_DATA_OR_SKIP(csv, "mpu9250-xzhou-2020/part8_tumble_mag_2min.csv");
  std::vector<std::string> args{"calibrate", csv.string(), "--skip-bad", "--json"};
  args.insert(args.end(), kLabFixtureArgs.begin(), kLabFixtureArgs.end());
  const Json j = runJson(args);
  const Json& lab = j.at("mag").at("methods").at("lab");
  Mat3 atilde_lab;
  atilde_lab << 0.03267888983, 0.0008710768207, 0.0008769045303,  //
      0.001121688442, 0.03192564459, -0.0001774699295,            //
      -0.001541315108, 0.0007667360073, 0.02982739678;
  const Vec3 btilde_lab(-0.5865810319, -0.600074141, 1.057826661);
  // The lab's figures carry 10 significant digits (relative rounding <= 5e-10 per element), so a
  // per-element relative tolerance of 1e-8 is meaningful for every element, even the smallest.
  EXPECT_LE(maxElementwiseRelativeError(mat3(lab.at("Atilde")), atilde_lab), 1e-8)
      << "Atilde =\n" << mat3(lab.at("Atilde"));
  EXPECT_LE(maxElementwiseRelativeError(vec3(lab.at("Btilde")), btilde_lab), 1e-8)
      << "Btilde = " << vec3(lab.at("Btilde")).transpose();
  EXPECT_EQ(lab.at("iterations").get<int>(), 20);
}

TEST_F(CliLabFixture, NormsBeforeAndAfterMatchTheLabsTableTo1e6) {
  IMUCAL_REAL_DATA_OR_SKIP(csv, "mpu9250-xzhou-2020/part8_tumble_mag_2min.csv");
  std::vector<std::string> args{"calibrate", csv.string(), "--skip-bad", "--json"};
  args.insert(args.end(), kLabFixtureArgs.begin(), kLabFixtureArgs.end());
  const Json j = runJson(args);
  const Json& raw = j.at("mag").at("raw").at("train");
  const Json& after = j.at("mag").at("methods").at("lab").at("train");
  // The lab prints 6 decimals (rounding <= 5e-7); std with N − 1.
  EXPECT_NEAR(raw.at("mean").get<double>(), 51.834375, 1e-6);
  EXPECT_NEAR(raw.at("std").get<double>(), 16.340154, 1e-6);
  EXPECT_NEAR(after.at("mean").get<double>(), 0.996621, 1e-6);
  EXPECT_NEAR(after.at("std").get<double>(), 0.058028, 1e-6);
  EXPECT_EQ(raw.at("n").get<int>(), 4683);
  EXPECT_EQ(after.at("n").get<int>(), 4683);
}

TEST_F(CliLabFixture, SkipBadReportsTheTruncatedLastLineOnStderr) {
  IMUCAL_REAL_DATA_OR_SKIP(csv, "mpu9250-xzhou-2020/part8_tumble_mag_2min.csv");
  std::vector<std::string> args{"calibrate", csv.string(), "--skip-bad", "--json"};
  args.insert(args.end(), kLabFixtureArgs.begin(), kLabFixtureArgs.end());
  const RunResult r = run(args);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("4683 samples; dropped 1 malformed (line 4684)"), std::string::npos)
      << r.err;
}

TEST_F(CliLabFixture, WithoutSkipBadTheTruncatedLineStopsWithFileAndLine) {
  IMUCAL_REAL_DATA_OR_SKIP(csv, "mpu9250-xzhou-2020/part8_tumble_mag_2min.csv");
  std::vector<std::string> args{"calibrate", csv.string(), "--json"};
  args.insert(args.end(), kLabFixtureArgs.begin(), kLabFixtureArgs.end());
  const RunResult r = run(args);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("part8_tumble_mag_2min.csv:4684"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--skip-bad"), std::string::npos) << "the message should name the way out";
  EXPECT_EQ(r.out, "") << "no report is printed for a file that could not be read";
}

// ------------------------------------------------------------------------------------------------
// 2. simulate → calibrate with the truth.
//
// One simulation of 4000 samples (seed 7) is split into two files of 2000: the first half trains,
// the second half validates; both halves share the truth (same seed, same D and b).

class CliRoundTrip : public Cli {
 protected:
  static constexpr std::size_t kN = 2000;
  void SetUp() override {
    Cli::SetUp();
    ASSERT_NO_FATAL_FAILURE(simulate("lab", 2 * kN, 7, file("all.csv"),
                                     {"--truth", file("truth.json").string()}));
    writeRows(file("all.csv"), file("train.csv"), 0, kN);
    writeRows(file("all.csv"), file("valid.csv"), kN, kN);
  }
  Json calibrate(std::vector<std::string> extra) {
    std::vector<std::string> args{"calibrate", file("train.csv").string(), "--json"};
    args.insert(args.end(), extra.begin(), extra.end());
    return runJson(args);
  }
};

TEST_F(CliRoundTrip, MleBiasErrorIsBelowFourTimesTheBiasFloor) {
  const Json j = calibrate({"--method", "mle", "--truth", file("truth.json").string()});
  // With full coverage of a near-sphere the bias floor is about 3σ/√N (issue 2, Acceptance).
  const double floor_accel = 3.0 * kAccelSigma_g / std::sqrt(double(kN));  // 3.4e-3 g
  const double floor_mag = 3.0 * kMagSigma_uT / std::sqrt(double(kN));     // 0.16 µT
  EXPECT_EQ(j.at("accel").at("raw").at("train").at("n").get<std::size_t>(), kN);
  EXPECT_LT(j.at("accel").at("methods").at("mle").at("bias_error").get<double>(),
            4.0 * floor_accel);
  EXPECT_LT(j.at("mag").at("methods").at("mle").at("bias_error").get<double>(), 4.0 * floor_mag);
}

TEST_F(CliRoundTrip, MleCorrectedNormStdIsWithin15PercentOfTheNoiseOnTrainingAndValidationData) {
  const Json j = calibrate({"--method", "mle", "--validate", file("valid.csv").string()});
  // In radius units (1 g; 1 field unit = |field|) the noise is σ/|v| = 0.05 for both sensors;
  // A ≈ D⁻¹ rescales it by the distortion, at most ±10 % (D = I + 0.2·diag(U − 0.5) + ...).
  for (const char* sensor : {"accel", "mag"}) {
    SCOPED_TRACE(sensor);
    const Json& mle = j.at(sensor).at("methods").at("mle");
    EXPECT_NEAR(mle.at("train").at("std").get<double>(), kNoiseFraction, 0.15 * kNoiseFraction);
    EXPECT_NEAR(mle.at("valid").at("std").get<double>(), kNoiseFraction, 0.15 * kNoiseFraction);
    EXPECT_EQ(mle.at("valid").at("n").get<std::size_t>(), kN);
    // The mean norm exceeds the radius by about σ² (E|v + n| ≈ |v| + σ²/|v|), and scatters by
    // σ/√N: allow σ² + 4σ/√N (7e-3).
    const double tol_mean = kNoiseFraction * kNoiseFraction + 4.0 * kNoiseFraction / std::sqrt(double(kN));
    EXPECT_NEAR(mle.at("valid").at("mean").get<double>(), 1.0, tol_mean);
  }
}

TEST_F(CliRoundTrip, RawCountFileGivesTheSameFitAsEngineeringUnitsWithinQuantisation) {
  // Same seed, same truth and noise; the files differ only in their quantisation (eng: the
  // simulator's 16383.5 LSB/g; raw: 16384 LSB/g, 0.15 µT/LSB), about 1 LSB = 6e-5 g per value.
  ASSERT_NO_FATAL_FAILURE(simulate("lab", kN, 7, file("eng.csv")));
  ASSERT_NO_FATAL_FAILURE(simulate("lab", kN, 7, file("raw.csv"), {"--units", "raw"}));
  const Json eng = runJson({"calibrate", file("eng.csv").string(), "--method", "mle", "--json"});
  const Json raw = runJson({"calibrate", file("raw.csv").string(), "--method", "mle", "--json",
                            "--units", "raw", "--gyro-range", "2000"});
  for (const char* sensor : {"accel", "mag"}) {
    SCOPED_TRACE(sensor);
    const Json& e = eng.at(sensor).at("methods").at("mle");
    const Json& r = raw.at(sensor).at("methods").at("mle");
    EXPECT_EQ(r.at("train").at("n").get<std::size_t>(), kN) << "no raw sample may be dropped";
    // Relative to the largest element of the matrix / vector.
    EXPECT_LT(relativeToLargest(mat3(r.at("A")), mat3(e.at("A"))), 1e-4);
    EXPECT_LT(relativeToLargest(vec3(r.at("b")), vec3(e.at("b"))), 1e-4);
  }
}

// ------------------------------------------------------------------------------------------------
// 3. The params file (imucal.params/1).

class CliParamsFile : public Cli {
 protected:
  static constexpr std::size_t kN = 2000;
  void SetUp() override {
    Cli::SetUp();
    ASSERT_NO_FATAL_FAILURE(simulate("lab", kN, 7, file("train.csv")));
  }
  Json writeParams(std::vector<std::string> extra) {
    std::vector<std::string> args{"calibrate", file("train.csv").string(), "--out",
                                  file("params.json").string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const RunResult r = run(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("wrote " + file("params.json").string()), std::string::npos) << r.err;
    Json j = Json::parse(readFile(file("params.json")), nullptr, false);
    EXPECT_FALSE(j.is_discarded());
    return j;
  }
};

bool isMatrix3(const Json& j) {
  if (!j.is_array() || j.size() != 3) return false;
  return std::all_of(j.begin(), j.end(), [](const Json& row) {
    return row.is_array() && row.size() == 3 &&
           std::all_of(row.begin(), row.end(), [](const Json& e) { return e.is_number(); });
  });
}

bool isVector3(const Json& j) {
  return j.is_array() && j.size() == 3 &&
         std::all_of(j.begin(), j.end(), [](const Json& e) { return e.is_number(); });
}

TEST_F(CliParamsFile, HasTheSchemaOfTheIssue) {
  const Json j = writeParams({});
  EXPECT_EQ(j.at("format"), "imucal.params/1");
  for (const char* sensor : {"accel", "mag"}) {
    SCOPED_TRACE(sensor);
    ASSERT_TRUE(j.contains(sensor));
    const Json& s = j.at(sensor);
    EXPECT_TRUE(isMatrix3(s.at("A")));
    EXPECT_TRUE(isVector3(s.at("b")));
    EXPECT_TRUE(s.at("radius").is_number());
    EXPECT_TRUE(isMatrix3(s.at("Atilde")));
    EXPECT_TRUE(isVector3(s.at("Btilde")));
    EXPECT_EQ(s.at("method"), "mle") << "--method all saves mle";
    EXPECT_EQ(s.at("samples").get<std::size_t>(), kN);
    // residual_rms is |corrected| − radius in radius units: about σ/|v| = 0.05.
    EXPECT_NEAR(s.at("residual_rms").get<double>(), kNoiseFraction, 0.15 * kNoiseFraction);
    EXPECT_EQ(s.at("dropped").at("saturated").get<int>(), 0);
    EXPECT_EQ(s.at("dropped").at("malformed").get<int>(), 0);
  }
  EXPECT_EQ(j.at("accel").at("radius").get<double>(), 1.0);
  EXPECT_EQ(j.at("mag").at("radius").get<double>(), 1.0) << "without --field, 1 field unit";
}

TEST_F(CliParamsFile, CorrectionByABAgreesWithTheLabsAtildeBtildeForm) {
  const Json j = writeParams({});
  const std::vector<imucal::Sample> samples = readSamples(file("train.csv"));
  ASSERT_EQ(samples.size(), kN);
  for (const char* sensor : {"accel", "mag"}) {
    SCOPED_TRACE(sensor);
    const Json& s = j.at(sensor);
    const Mat3 A = mat3(s.at("A"));
    const Vec3 b = vec3(s.at("b"));
    const double radius = s.at("radius").get<double>();
    const Mat3 At = mat3(s.at("Atilde"));
    const Vec3 Bt = vec3(s.at("Btilde"));
    double worst = 0.0;
    double norm_sum = 0.0;
    for (const imucal::Sample& x : samples) {
      const Vec3 m = std::string(sensor) == "accel" ? x.accel_g : x.mag_uT;
      const Vec3 corrected = A * (m - b);
      worst = std::max(worst, (corrected / radius - (At * m + Bt)).lpNorm<Eigen::Infinity>());
      norm_sum += corrected.norm();
    }
    // Both forms are the same affine map written out to 17 digits: agreement to rounding
    // (|m| up to ~80 µT, elements ~1e-2: 1e-12 is many ulps).
    EXPECT_LT(worst, 1e-12);
    // |A(m − b)| ≈ radius: mean within σ² + 4σ/√N of it (radius units).
    const double tol = kNoiseFraction * kNoiseFraction + 4.0 * kNoiseFraction / std::sqrt(double(kN));
    EXPECT_NEAR(norm_sum / double(kN) / radius, 1.0, tol);
  }
}

TEST_F(CliParamsFile, FieldOptionMakesTheMagRadiusAndTheCorrectedMagNormsThatField) {
  const Json j = writeParams({"--field", "47.0"});
  EXPECT_EQ(j.at("mag").at("radius").get<double>(), 47.0);
  EXPECT_EQ(j.at("accel").at("radius").get<double>(), 1.0) << "--field is for the magnetometer";
  const std::vector<imucal::Sample> samples = readSamples(file("train.csv"));
  ASSERT_EQ(samples.size(), kN);
  const Mat3 A = mat3(j.at("mag").at("A"));
  const Vec3 b = vec3(j.at("mag").at("b"));
  double sum = 0.0;
  for (const imucal::Sample& x : samples) sum += (A * (x.mag_uT - b)).norm();
  const double tol = 47.0 * (kNoiseFraction * kNoiseFraction + 4.0 * kNoiseFraction / std::sqrt(double(kN)));
  EXPECT_NEAR(sum / double(kN), 47.0, tol);  // ±0.33 µT
}

// ------------------------------------------------------------------------------------------------
// 4. Bad input: a clear message, a non-zero exit, and never an overwritten calibration.

class CliBadInput : public Cli {
 protected:
  void SetUp() override {
    Cli::SetUp();
    ASSERT_NO_FATAL_FAILURE(simulate("lab", 2000, 7, file("good.csv")));
    const RunResult r = run({"calibrate", file("good.csv").string(), "--out", params().string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    good_params_ = readFile(params());
    ASSERT_FALSE(good_params_.empty());
  }
  [[nodiscard]] fs::path params() const { return file("params.json"); }
  /// calibrate `input` onto the good params file; the file must stay byte-identical.
  RunResult calibrateOntoGoodParams(const fs::path& input, std::vector<std::string> extra = {}) {
    std::vector<std::string> args{"calibrate", input.string(), "--out", params().string()};
    args.insert(args.end(), extra.begin(), extra.end());
    RunResult r = run(args);
    const std::string now = readFile(params());
    if (now != good_params_) {
      const Json j = Json::parse(now, nullptr, false);
      ADD_FAILURE() << "the good calibration was overwritten; the file now holds "
                    << (j.is_discarded() ? std::string("invalid JSON")
                                         : j.value("accel", Json::object()).dump())
                    << "\nstderr:\n" << r.err;
    }
    // No temporary file of the atomic write is left behind.
    std::size_t entries = 0;
    for (const auto& e : fs::directory_iterator(dir_)) {
      if (e.path().filename().string().rfind("params.json", 0) == 0) ++entries;
    }
    EXPECT_EQ(entries, 1u);
    return r;
  }
  std::string good_params_;
};

TEST_F(CliBadInput, AnOutputNamingAnInputOrAnotherOutputIsRefusedAndNothingIsWritten) {
  const std::string good = readFile(file("good.csv"));
  // --out onto the recording itself (also through another spelling of its path).
  for (const std::string& out : {file("good.csv").string(), (dir_ / "." / "good.csv").string()}) {
    const RunResult r = run({"calibrate", file("good.csv").string(), "--out", out});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("same file as FILE"), std::string::npos) << r.err;
    EXPECT_EQ(readFile(file("good.csv")), good);
  }
  // --trace and --out onto one file: one of the two would be lost.
  const RunResult both = run({"calibrate", file("good.csv").string(), "--method", "online", "--out",
                              params().string(), "--trace", params().string()});
  EXPECT_EQ(both.exit_code, 2) << both.err;
  EXPECT_NE(both.err.find("name the same file"), std::string::npos) << both.err;
  EXPECT_EQ(readFile(params()), good_params_);
  // simulate: the samples and their truth onto one file.
  const RunResult sim = run({"simulate", "--out", file("s.csv").string(), "--truth", file("s.csv").string()});
  EXPECT_EQ(sim.exit_code, 2) << sim.err;
  EXPECT_FALSE(fs::exists(file("s.csv")));
}

TEST_F(CliBadInput, ATruthWithoutTheSensorIsNamed) {
  // An ellipse2d truth holds neither accel nor mag: it was ignored without a word.
  ASSERT_EQ(run({"simulate", "--case", "ellipse2d", "--out", file("e.csv").string(), "--truth",
                 file("et.json").string()}).exit_code, 0);
  const RunResult r = run({"calibrate", file("good.csv").string(), "--method", "mle", "--truth", file("et.json").string()});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("holds no accel truth"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("holds no mag truth"), std::string::npos) << r.err;
}

TEST_F(CliBadInput, AValidationFileWithoutTheSensorsColumnsValidatesNothing) {
  // A gyro-only log as --validate: no accel or mag vectors, so no validation row (it printed a
  // mean and std of 0).
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "5", "--out", file("still.csv").string()}).exit_code, 0);
  const RunResult r = run({"calibrate", file("good.csv").string(), "--method", "mle", "--validate",
                           file("still.csv").string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("has no accel columns (ax,ay,az): no validation of accel"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("has no mag columns (mx,my,mz): no validation of mag"), std::string::npos) << r.err;
  const Json j = Json::parse(r.out);
  for (const char* sensor : {"accel", "mag"}) {
    EXPECT_FALSE(j[sensor]["raw"].contains("valid")) << j[sensor].dump();
    EXPECT_TRUE(j[sensor]["raw"].contains("train")) << j[sensor].dump();
  }
}

TEST_F(CliBadInput, OnlineGyroGoesToTheParamsFileOnlyOnceItPassesTheServicesGate) {
  // A smooth tumble with a gyro, 20 000 samples: the filter's bias std ends far below the gate
  // of 0.05 deg/s, so the gyro is in the params file.
  const std::string eng = file("smooth.csv").string();
  ASSERT_EQ(run({"simulate", "--path", "smooth", "--samples", "20000", "--out", eng}).exit_code, 0);
  const RunResult good = run({"calibrate", eng, "--method", "online", "--out", file("p1.json").string()});
  ASSERT_EQ(good.exit_code, 0) << good.err;
  EXPECT_NE(good.out.find("calibrated: bias and scale std meet the thresholds"), std::string::npos) << good.out;
  const Json p1 = Json::parse(readFile(file("p1.json")));
  ASSERT_TRUE(p1.contains("gyro")) << p1.dump();
  EXPECT_LE(p1["gyro"]["bias_std"][0].get<double>(), 0.05);
  // The same motion in raw counts read at the wrong gyro range (250 instead of 2000 deg/s: the
  // rates 8x too small): the ellipsoids calibrate, the gyro filter does not converge, and its
  // estimate stays out of the file (it was written, with a bias std of ~0.4 deg/s).
  const std::string raw = file("raw.csv").string();
  ASSERT_EQ(run({"simulate", "--path", "smooth", "--samples", "20000", "--units", "raw", "--out", raw}).exit_code, 0);
  const RunResult bad = run({"calibrate", raw, "--units", "raw", "--method", "online", "--out", file("p2.json").string()});
  ASSERT_EQ(bad.exit_code, 0) << bad.err;
  EXPECT_NE(bad.err.find("the gyro estimate is not in"), std::string::npos) << bad.err;
  const Json p2 = Json::parse(readFile(file("p2.json")));
  EXPECT_TRUE(p2.contains("accel") && p2.contains("mag")) << p2.dump();
  EXPECT_FALSE(p2.contains("gyro")) << p2.dump();
}

TEST_F(CliBadInput, UnitsThatLookWrongAreNamedWithWhatTheyProbablyAre) {
  // The good log (g, uT) rewritten as m/s^2 and gauss: the fits in field units still work, but
  // the user is told the units look wrong (before, "raw 10.8 g" and "raw 0.5 uT" without a word).
  const RunResult plain = run({"calibrate", file("good.csv").string(), "--method", "mle"});
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_EQ(plain.err.find("warning"), std::string::npos) << plain.err;
  std::istringstream in(readFile(file("good.csv")));
  std::string out;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || std::isdigit(static_cast<unsigned char>(line[0])) == 0) {
      out += line + "\n";
      continue;
    }
    std::vector<double> v;
    std::istringstream f(line);
    for (std::string x; std::getline(f, x, ',');) v.push_back(std::stod(x));
    ASSERT_EQ(v.size(), 7U) << line;  // t, accel, mag
    std::ostringstream o;
    o.precision(10);
    o << v[0];
    for (int k = 1; k <= 3; ++k) o << ',' << v[static_cast<std::size_t>(k)] * 9.80665;  // m/s^2
    for (int k = 4; k <= 6; ++k) o << ',' << v[static_cast<std::size_t>(k)] * 0.01;     // gauss
    out += o.str() + "\n";
  }
  writeFile(file("si.csv"), out);
  const RunResult r = run({"calibrate", file("si.csv").string(), "--method", "mle"});
  EXPECT_NE(r.err.find("warning: the accelerometer's median |a| is"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("m/s^2 would read 9.8"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("warning: the magnetometer's median |m| is"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("gauss would read ~0.5"), std::string::npos) << r.err;
  // Seconds in a t_ms column: 0.01 ms steps read as 100 kHz.
  std::string ms = "t_ms,ax,ay,az\n";
  for (int k = 0; k < 20; ++k) ms += std::to_string(0.01 * k) + (k % 2 == 0 ? ",0,0,1\n" : ",0,1,0\n");
  writeFile(file("ms.csv"), ms);
  const RunResult t = run({"calibrate", file("ms.csv").string(), "--method", "naive"});
  EXPECT_NE(t.err.find("the median time step gives 100000 Hz"), std::string::npos) << t.err;
  // Raw counts read as g: every sample beyond the 16 g range, so nothing is left.
  writeFile(file("counts.csv"), "ax,ay,az\n" + std::string("120,-340,16384\n") + "-15000,2000,9000\n");
  const RunResult c = run({"calibrate", file("counts.csv").string()});
  EXPECT_EQ(c.exit_code, 1);
  EXPECT_NE(c.err.find("every sample is at or beyond its full-scale range: raw counts need --units raw"), std::string::npos) << c.err;
}

TEST_F(CliBadInput, SimulateWritesItsSamplesAndTruthBothOrNeither) {
  // A truth that cannot be written: the existing samples file stays as it was (before, it was
  // replaced by new samples whose truth then never got written).
  const std::string good = readFile(file("good.csv"));
  const std::string good_meta = readFile(file("good.csv.meta.json"));  // its sidecar (issue 20)
  const RunResult r = run({"simulate", "--seed", "8", "--out", file("good.csv").string(), "--truth",
                           file("no/such/dir/t.json").string()});
  // Checked before anything is simulated or written (issue 20): a usage error naming the folder.
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--truth: folder " + file("no/such/dir").string() + " does not exist"), std::string::npos) << r.err;
  EXPECT_EQ(readFile(file("good.csv")), good);
  EXPECT_FALSE(good_meta.empty());
  EXPECT_EQ(readFile(file("good.csv.meta.json")), good_meta);
  std::size_t entries = 0;  // no temporary file left behind: the samples and their sidecar only
  for (const auto& e : fs::directory_iterator(dir_)) entries += e.path().filename().string().rfind("good.csv", 0) == 0;
  EXPECT_EQ(entries, 2u);
  // A folder as --out is named as such (the message said "cannot replace: Success").
  fs::create_directories(file("adir"));
  const RunResult d = run({"simulate", "--out", file("adir").string()});
  EXPECT_EQ(d.exit_code, 2) << d.err;
  EXPECT_NE(d.err.find("is a folder"), std::string::npos) << d.err;
}

TEST_F(CliBadInput, SensorHeldInOneOrientationFailsAndKeepsTheParamsFile) {
  // 500 samples of one orientation with the lab's 5 % noise: a small cluster, not an ellipsoid.
  writeCap(file("cluster.csv"), 500, 0.0, 0.05, 3);
  const RunResult r = calibrateOntoGoodParams(file("cluster.csv"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("accel mle failed"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not writing " + params().string()), std::string::npos) << r.err;
}

TEST_F(CliBadInput, SamplesInAPlaneFailWithAPlaneMessageAndKeepTheParamsFile) {
  // The sensor turned about z only: every sample has az = 0.
  std::ostringstream csv;
  csv << "ax,ay,az\n";
  for (int i = 0; i < 500; ++i) {
    const double phi = 2.0 * 3.14159265358979323846 * i / 500.0;
    csv << std::cos(phi) << ',' << std::sin(phi) << ",0\n";
  }
  writeFile(file("plane.csv"), csv.str());
  const RunResult r = calibrateOntoGoodParams(file("plane.csv"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("plane"), std::string::npos) << r.err;
}

TEST_F(CliBadInput, OnlineEstimateOfPureNoiseIsNotAcceptedAndKeepsTheParamsFile) {
  // Independent normal vectors (no surface at all): the online estimators never pass their
  // coverage and uncertainty gates, so their estimate must not become a params file.
  std::mt19937_64 rng(31);
  std::normal_distribution<double> g(0.0, 1.0);
  std::ostringstream csv;
  csv << "ax,ay,az\n";
  for (int i = 0; i < 5000; ++i) csv << 0.3 * g(rng) << ',' << 0.3 * g(rng) << ',' << 0.3 * g(rng) << '\n';
  writeFile(file("noise.csv"), csv.str());
  const RunResult r = calibrateOntoGoodParams(file("noise.csv"), {"--method", "online"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("accel online refused: online: not calibrated"), std::string::npos) << r.err;
}

TEST_F(CliBadInput, EmptyFileFailsNamingTheFileAndKeepsTheParamsFile) {
  writeFile(file("empty.csv"), "");
  const RunResult r = calibrateOntoGoodParams(file("empty.csv"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("empty.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("header"), std::string::npos) << r.err;
}

TEST_F(CliBadInput, EmptyHeaderlessLogFailsWithNoSamples) {
  writeFile(file("empty.csv"), "");
  const RunResult r = calibrateOntoGoodParams(file("empty.csv"), {"--columns", "ax,ay,az"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("empty.csv: no samples to work with"), std::string::npos) << r.err;
  // A header and nothing else: the same, without a table of zeros before it.
  writeFile(file("header.csv"), "t,ax,ay,az,mx,my,mz\n");
  const RunResult h = calibrateOntoGoodParams(file("header.csv"));
  EXPECT_EQ(h.exit_code, 1);
  EXPECT_NE(h.err.find("header.csv: no samples to work with"), std::string::npos) << h.err;
  EXPECT_EQ(h.out.find("0.000000"), std::string::npos) << h.out;
  const RunResult rep = run({"report", file("header.csv").string(), "--out", file("rep").string()});
  EXPECT_EQ(rep.exit_code, 1) << rep.err;
  EXPECT_EQ(rep.err.find("gnuplot failed"), std::string::npos) << rep.err;
}

TEST_F(CliBadInput, NanIsAMalformedLineReportedWithItsLineNumber) {
  writeCap(file("tumble.csv"), 100, 180.0, 0.05, 5);
  // Line 1 is the header; make data line 42 (file line 43) carry a NaN.
  std::istringstream in(readFile(file("tumble.csv")));
  std::ostringstream out;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) out << (n == 43 ? "0.1,0.2,nan" : line) << '\n';
  writeFile(file("nan.csv"), out.str());
  const RunResult r = calibrateOntoGoodParams(file("nan.csv"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("nan.csv:43"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not a finite number"), std::string::npos) << r.err;
}

TEST_F(CliBadInput, NanLineIsSkippedAndCountedWithSkipBad) {
  writeCap(file("tumble.csv"), 100, 180.0, 0.05, 5);
  std::string text = readFile(file("tumble.csv")) + "0.1,inf,0.3\n";  // file line 102
  writeFile(file("inf.csv"), text);
  const RunResult r = run({"calibrate", file("inf.csv").string(), "--skip-bad", "--method", "lab"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("100 samples; dropped 1 malformed (line 102)"), std::string::npos) << r.err;
}

TEST_F(CliBadInput, FewerThanTenSamplesFailNamingTheCountAndKeepTheParamsFile) {
  writeCap(file("few.csv"), 7, 180.0, 0.05, 9);
  const RunResult r = calibrateOntoGoodParams(file("few.csv"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("need at least 10 samples"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("got 7"), std::string::npos) << r.err;
}

// A 20° cap: the sensor tipped by at most 20° (3 % of the sphere) with the lab's 5 % noise. The
// 9 ellipsoid parameters are not determined by such data. As of 71b48c4/31ded1f, naive and mle
// fail on it but lab "succeeds" with a corrected std of ~0.2 (4σ).
TEST_F(CliBadInput, OneSensorFailingKeepsTheParamsFile) {
  // A log whose accelerometer tumbled over the whole sphere but whose magnetometer saw only a
  // 20-degree cap: the accel fits succeed, the mag fits fail, and the good file must survive.
  std::mt19937_64 rng(12);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double cmin = std::cos(20.0 * 3.14159265358979323846 / 180.0);
  {
    std::ofstream out(file("mixed.csv"), std::ios::trunc);
    out.precision(9);
    out << "ax,ay,az,mx,my,mz\n";
    for (int i = 0; i < 1000; ++i) {
      Eigen::Vector3d a(g(rng), g(rng), g(rng));
      a = a.normalized() * 1.0;
      const double c = cmin + (1.0 - cmin) * u(rng);
      const double sn = std::sqrt(std::max(0.0, 1.0 - c * c));
      const double phi = 2.0 * 3.14159265358979323846 * u(rng);
      out << a(0) + 0.05 * g(rng) << ',' << a(1) + 0.05 * g(rng) << ',' << a(2) + 0.05 * g(rng) << ','
          << 40 * (sn * std::cos(phi)) + 2 * g(rng) << ',' << 40 * (sn * std::sin(phi)) + 2 * g(rng)
          << ',' << 40 * c + 2 * g(rng) << '\n';
    }
  }
  const RunResult probe = run({"calibrate", file("mixed.csv").string(), "--json"});
  const Json report = Json::parse(probe.out, nullptr, false);
  ASSERT_FALSE(report.is_discarded()) << probe.err;
  ASSERT_FALSE(report.at("accel").at("methods").at("mle").contains("error"))
      << "precondition: the accelerometer fits";
  ASSERT_TRUE(report.at("mag").at("methods").at("mle").contains("error"))
      << "precondition: the magnetometer cap does not fit";
  const RunResult r = calibrateOntoGoodParams(file("mixed.csv"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("not writing"), std::string::npos) << r.err;
}

TEST_F(CliBadInput, LabFitOfATwentyDegreeCapIsRejectedNotReturnedAsAGarbageFit) {
  // Issue 2, Acceptance: "Degenerate input (... all samples in a plane or in a small cluster ...)
  // gives a clear error and a non-zero exit, never a garbage fit."
  // The lab iteration shrinks towards a small sphere on a cap and reports a plausible fit; the
  // geometric fit's verdict on whether the data determine an ellipsoid applies to every method.
  writeCap(file("cap.csv"), 500, 20.0, 0.05, 11);
  // Issue 20: the lab's result is shown (so its numbers can be reproduced), with the warning
  // that says why it is weak, and the job still exits non-zero (unless --force accepts it).
  const RunResult r = run({"calibrate", file("cap.csv").string(), "--method", "lab"});
  EXPECT_NE(r.exit_code, 0) << "a 20-degree cap was accepted by --method lab:\n" << r.out << r.err;
  EXPECT_NE(r.out.find("(lab: warning, weak fit: "), std::string::npos) << r.out;
}

// ------------------------------------------------------------------------------------------------
// 5. fit2d on the simulated 2D sensor: centre (0.3, −0.2), semi-axes (1.2, 0.8), R = 1,
//    rotation 0, σ = 0.05·R per axis (simulate's default --noise).

using CliFit2d = Cli;

struct Fit2dOutput {
  double x0 = NAN, y0 = NAN, a = NAN, b = NAN;
  double before_std = NAN, after_std = NAN;
};

Fit2dOutput parseFit2d(const std::string& out) {
  Fit2dOutput f;
  std::smatch m;
  const std::regex params(R"(x0 = (\S+) .*y0 = (\S+) .*a = (\S+)\s+b = (\S+))");
  if (std::regex_search(out, m, params)) {
    f.x0 = std::stod(m[1]);
    f.y0 = std::stod(m[2]);
    f.a = std::stod(m[3]);
    f.b = std::stod(m[4]);
  }
  const std::regex before(R"(before \[[^\]]*\]\s+mean\s+\S+\s+std\s+(\S+))");
  if (std::regex_search(out, m, before)) f.before_std = std::stod(m[1]);
  // The first "after" line belongs to the two-step fit (the conic's follows).
  const std::regex after(R"(after \[R units\]\s+mean\s+\S+\s+std\s+(\S+))");
  if (std::regex_search(out, m, after)) f.after_std = std::stod(m[1]);
  return f;
}

TEST_F(CliFit2d, TwoStepFitRecoversTheSimulatedCentreAndSemiAxes) {
  constexpr std::size_t kN = 2000;
  constexpr double kSigma = 0.05;
  ASSERT_NO_FATAL_FAILURE(simulate("ellipse2d", kN, 3, file("e.csv")));
  const RunResult r = run({"fit2d", file("e.csv").string(), "--radius", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Fit2dOutput f = parseFit2d(r.out);
  // As in tests/estimator/test_ellipse2d.cpp: a centre coordinate or semi-axis is informed by
  // about half the points, sd = σ·√(2/N); allow 5·1.3·sd, plus the O(σ²) shrinkage toward a
  // circle of an algebraic fit on the semi-axes, 6·σ²/b_true.
  const double sd = kSigma * std::sqrt(2.0 / double(kN));
  const double tol_centre = 5.0 * 1.3 * sd;                    // 0.010
  const double tol_axis = tol_centre + 6.0 * kSigma * kSigma / 0.8;  // 0.029
  EXPECT_NEAR(f.x0, 0.3, tol_centre) << r.out;
  EXPECT_NEAR(f.y0, -0.2, tol_centre) << r.out;
  EXPECT_NEAR(f.a, 1.2, tol_axis) << r.out;
  EXPECT_NEAR(f.b, 0.8, tol_axis) << r.out;
}

TEST_F(CliFit2d, CorrectedNormStdIsNearTheNoiseAndFarBelowTheRawStd) {
  constexpr std::size_t kN = 2000;
  constexpr double kSigma = 0.05;
  ASSERT_NO_FATAL_FAILURE(simulate("ellipse2d", kN, 3, file("e.csv")));
  const RunResult r = run({"fit2d", file("e.csv").string(), "--radius", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Fit2dOutput f = parseFit2d(r.out);
  // Before: the ellipse itself spreads the norms (|p| from 0.4 to 1.6: std ~0.3). After: only the
  // noise, σ·R/s with s between the semi-axes 0.8 and 1.2.
  EXPECT_GT(f.before_std, 0.2) << r.out;
  EXPECT_LT(f.after_std, 0.25 * f.before_std) << r.out;
  EXPECT_GT(f.after_std, 0.85 * kSigma / 1.2) << r.out;
  EXPECT_LT(f.after_std, 1.15 * kSigma / 0.8) << r.out;
}

// ------------------------------------------------------------------------------------------------
// 6. demo: the lab's table on a simulated tumble.

using CliDemo = Cli;

struct Row {
  double train_mean = NAN, train_std = NAN, valid_mean = NAN, valid_std = NAN;
};

/// sensor → row label → the first four numbers of the row.
std::map<std::string, std::map<std::string, Row>> parseTable(const std::string& out) {
  std::map<std::string, std::map<std::string, Row>> t;
  std::istringstream in(out);
  std::string line;
  std::string sensor;
  const std::regex head(R"(^(accel|mag): )");
  const std::regex row(R"(^  (raw|naive|lab|mle)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+))");
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_search(line, m, head)) {
      sensor = m[1];
    } else if (!sensor.empty() && std::regex_search(line, m, row)) {
      t[sensor][m[1]] = {std::stod(m[2]), std::stod(m[3]), std::stod(m[4]), std::stod(m[5])};
    }
  }
  return t;
}

TEST_F(CliDemo, PrintsRawNaiveLabAndMleRowsForAccelAndMag) {
  const RunResult r = run({"demo"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto table = parseTable(r.out);
  for (const char* sensor : {"accel", "mag"}) {
    for (const char* label : {"raw", "naive", "lab", "mle"}) {
      ASSERT_TRUE(table.count(sensor) && table.at(sensor).count(label))
          << "no " << sensor << " " << label << " row in:\n" << r.out;
    }
  }
}

TEST_F(CliDemo, MleAccelTrainStdIsWithin15PercentOfTheNoise) {
  const RunResult r = run({"demo"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto table = parseTable(r.out);
  ASSERT_TRUE(table.count("accel") && table.at("accel").count("mle")) << r.out;
  const Row& mle = table.at("accel").at("mle");
  EXPECT_NEAR(mle.train_std, kAccelSigma_g, 0.15 * kAccelSigma_g);
  EXPECT_NEAR(mle.valid_std, kAccelSigma_g, 0.15 * kAccelSigma_g);
  // The raw accel norms spread by the distortion and a bias of up to 0.5 g per axis.
  EXPECT_GT(table.at("accel").at("raw").train_std, 4.0 * kAccelSigma_g);
}

TEST_F(CliDemo, MagRowsAreInFieldUnitsByDefaultAsInCalibrate) {
  // Issue 20: demo used the simulated 47.64 uT while calibrate (and demo's own --help) said 1.
  const RunResult r = run({"demo"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto table = parseTable(r.out);
  ASSERT_TRUE(table.count("mag") && table.at("mag").count("mle")) << r.out;
  EXPECT_NE(r.out.find("mag: norm of the raw vectors in uT, of the corrected vectors in field units"),
            std::string::npos) << r.out;
  const Row& mle = table.at("mag").at("mle");
  const double n = 1000.0;
  EXPECT_NEAR(mle.train_mean, 1.0, kNoiseFraction * kNoiseFraction + 4.0 * kNoiseFraction / std::sqrt(n));
  EXPECT_NEAR(mle.train_std, kNoiseFraction, 0.15 * kNoiseFraction);
}

TEST_F(CliDemo, MagRowsAreInMicroteslaOfTheFieldGiven) {
  // --field with the simulated field's magnitude: corrected norms ≈ 47.64 µT, std ≈ σ.
  char field[32];
  std::snprintf(field, sizeof field, "%.4fuT", kFieldNorm_uT);
  const RunResult r = run({"demo", "--field", field});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto table = parseTable(r.out);
  ASSERT_TRUE(table.count("mag") && table.at("mag").count("mle")) << r.out;
  const Row& mle = table.at("mag").at("mle");
  const double n = 1000.0;  // demo's default training samples
  EXPECT_NEAR(mle.train_mean, kFieldNorm_uT,
              kFieldNorm_uT * (kNoiseFraction * kNoiseFraction + 4.0 * kNoiseFraction / std::sqrt(n)));
  EXPECT_NEAR(mle.train_std, kMagSigma_uT, 0.15 * kMagSigma_uT);
}

TEST_F(CliBadInput, DevicePresetRangesDecideSaturation) {
  // A BNO055 gyro counts 16 LSB/(deg/s) up to 2000 deg/s: 5000 counts (312.5 deg/s) is a real
  // reading with --device bno055, and saturated only when the user says the range is 250 deg/s.
  std::ostringstream csv;
  csv << "gx,gy,gz\n";
  for (int i = 0; i < 20; ++i) csv << (i == 10 ? 5000 : 16) << ",0,16\n";
  writeFile(file("bno.csv"), csv.str());
  const RunResult preset = run({"gyro", "bias", file("bno.csv").string(), "--device", "bno055"});
  EXPECT_NE(preset.err.find("20 samples; dropped nothing"), std::string::npos) << preset.err;
  const RunResult narrow = run({"gyro", "bias", file("bno.csv").string(), "--device", "bno055",
                                "--gyro-range", "250"});
  EXPECT_NE(narrow.err.find("19 samples; dropped 1 saturated"), std::string::npos) << narrow.err;
}

// ------------------------------------------------------------------------------------------------
// 7. Usage: CLI11 parse errors exit with 2 (app/commands.hpp: 0 ok, 1 the job failed, 2 usage).

using CliUsage = Cli;

TEST_F(CliUsage, UnknownOptionExitsWith2NamingTheOption) {
  ASSERT_NO_FATAL_FAILURE(simulate("lab", 100, 1, file("s.csv")));
  const RunResult r = run({"calibrate", file("s.csv").string(), "--no-such-option"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--no-such-option"), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
}

TEST_F(CliUsage, UnknownSubcommandExitsWith2) {
  const RunResult r = run({"no-such-command"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(r.err.empty());
}

TEST_F(CliUsage, NoSubcommandExitsWith2) {
  const RunResult r = run({});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("subcommand"), std::string::npos) << r.err;
}

TEST_F(CliUsage, MissingFileArgumentExitsWith2) {
  const RunResult r = run({"calibrate"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("FILE is required"), std::string::npos) << r.err;
}

TEST_F(CliUsage, NonexistentFileExitsWith2NamingIt) {
  const RunResult r = run({"calibrate", file("absent.csv").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("absent.csv"), std::string::npos) << r.err;
}

TEST_F(CliUsage, Fit2dWithoutRadiusExitsWith2) {
  ASSERT_NO_FATAL_FAILURE(simulate("ellipse2d", 100, 1, file("e.csv")));
  const RunResult r = run({"fit2d", file("e.csv").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--radius"), std::string::npos) << r.err;
}

TEST_F(CliUsage, InvalidChoiceExitsWith2) {
  ASSERT_NO_FATAL_FAILURE(simulate("lab", 100, 1, file("s.csv")));
  const RunResult r = run({"calibrate", file("s.csv").string(), "--method", "magic"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("magic"), std::string::npos) << r.err;
}

TEST_F(CliUsage, AResultThatCannotBeWrittenIsAFailure) {
  // stdout on a full disk: both std::cout (calibrate --json) and printf (gyro bias) output.
  ASSERT_NO_FATAL_FAILURE(simulate("lab", 500, 3, file("lab.csv")));
  ASSERT_EQ(run({"simulate", "--case", "stationary", "--duration", "5", "--out", file("still.csv").string()}).exit_code, 0);
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"calibrate", file("lab.csv").string(), "--json"},
        std::vector<std::string>{"gyro", "bias", file("still.csv").string()}}) {
    std::vector<std::string> argv{imucal::test::kImucal};
    argv.insert(argv.end(), args.begin(), args.end());
    imucal::test::Redirect io;
    io.out = "/dev/full";
    io.err = file("full.stderr");
    imucal::test::Child c = imucal::test::spawnChild(argv, io);
    c.out = "/dev/null";  // /dev/full reads as endless zeros: not read back
    const RunResult r = imucal::test::waitChild(c);
    EXPECT_EQ(r.exit_code, 1) << args.front() << ": " << r.err;
    EXPECT_NE(r.err.find("writing the output to stdout failed"), std::string::npos) << r.err;
  }
}

TEST_F(CliUsage, NanAndInfinityInNumericOptionsAreUsageErrors) {
  // NaN passes CLI::Range (every comparison with it is false): run --field nan was taken as
  // "no field", calibrate --percentile nan failed later with a misleading message.
  writeFile(file("x.csv"), "ax,ay,az\n0,0,1\n");  // FILE arguments must exist
  const std::string x = file("x.csv").string();
  const std::vector<std::vector<std::string>> cases{
      {"run", "--field", "nan"},          {"run", "--forgetting", "nan"},
      {"run", "--save-interval", "nan"},  {"calibrate", x, "--forgetting", "nan"},
      {"calibrate", x, "--percentile", "nan"}, {"calibrate", x, "--field", "inf"},
      {"simulate", "--out", file("s.csv").string(), "--noise", "nan"},
      {"record", "--source", "sim", "--out", file("r.csv").string(), "--duration", "nan"}};
  for (const auto& args : cases) {
    const RunResult r = run(args);
    EXPECT_EQ(r.exit_code, 2) << args[0] << " " << args[args.size() - 2] << ": " << r.err;
    EXPECT_NE(r.err.find("not a finite number"), std::string::npos) << r.err;
  }
  // A bound is printed in short form (it was DBL_MAX in 300 digits).
  const RunResult zero = run({"fit2d", x, "--radius", "0"});
  EXPECT_EQ(zero.exit_code, 2);
  EXPECT_LT(zero.err.size(), 200U) << zero.err;
  EXPECT_EQ(run({"fit2d", x, "--radius", "1e308"}).exit_code, 2);
}

TEST_F(CliUsage, SimulateNamesOptionsThatDoNothingForTheCaseAsked) {
  // --samples 5 with --case stationary wrote 180 000 samples without a word.
  const RunResult r = run({"simulate", "--case", "stationary", "--samples", "5", "--out", file("a.csv").string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("not used with --case stationary: --samples"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(file("a.csv")));
  const RunResult e = run({"simulate", "--case", "ellipse2d", "--units", "raw", "--out", file("e.csv").string()});
  EXPECT_EQ(e.exit_code, 2) << e.err;
  EXPECT_NE(e.err.find("--units"), std::string::npos) << e.err;
  const RunResult p = run({"simulate", "--publish", "--out", file("p.csv").string(), "--duration", "1"});
  EXPECT_EQ(p.exit_code, 2) << p.err;
  EXPECT_NE(p.err.find("not used with --publish: --out"), std::string::npos) << p.err;
  // What applies is taken.
  EXPECT_EQ(run({"simulate", "--case", "stationary", "--duration", "2", "--rate", "10", "--out", file("s.csv").string()}).exit_code, 0);
}

TEST_F(CliUsage, HelpExitsZeroAndStatesTheUnits) {
  const RunResult r = run({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("accelerometer in g"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("deg/s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("uT"), std::string::npos) << r.out;
}

TEST_F(CliUsage, EveryCommandHasHelpThatExitsZero) {
  for (const char* cmd : {"demo", "simulate", "calibrate", "fit2d"}) {
    SCOPED_TRACE(cmd);
    const RunResult r = run({cmd, "--help"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find(std::string("imucal ") + cmd), std::string::npos) << r.out;
  }
  const RunResult r = run({"calibrate", "--help"});
  EXPECT_NE(r.out.find("--units"), std::string::npos) << "calibrate documents the input units";
  EXPECT_NE(r.out.find("raw"), std::string::npos);
}

// Issue 17: control bytes from input files reached the terminal raw (a CSV cell holding ESC [2J
// cleared the screen of whoever read the error). Every message is printed through one escaping
// stream buffer (app/offline/terminal_text.hpp): ESC, BEL and bytes that are not UTF-8 as \xnn,
// valid UTF-8 (µ) kept as it is.
TEST_F(Cli, ControlBytesFromAnInputFileAreEscapedInTheErrorMessages) {
  writeFile(file("header.csv"), "\x1b[2J\x07junk,more\n1,2\n");
  writeFile(file("cell.csv"), "t,ax,ay,az\n0,\x1b[2J\x07\xff\xc2\xb5,1,2\n");
  const RunResult h = run({"calibrate", file("header.csv").string()});
  EXPECT_EQ(h.exit_code, 1) << h.err;
  EXPECT_NE(h.err.find("header '\\x1b[2J\\x07junk,more'"), std::string::npos) << h.err;
  const RunResult c = run({"calibrate", file("cell.csv").string()});
  EXPECT_EQ(c.exit_code, 1) << c.err;
  EXPECT_NE(c.err.find("'\\x1b[2J\\x07\\xff\xc2\xb5'"), std::string::npos) << c.err;
  const RunResult n = run({"calibrate", file("no\x1b[2Jsuch.csv").string()});  // a file name
  EXPECT_EQ(n.exit_code, 2) << n.err;
  EXPECT_NE(n.err.find("no\\x1b[2Jsuch.csv"), std::string::npos) << n.err;
  for (const RunResult* r : {&h, &c, &n}) {
    EXPECT_EQ(r->err.find('\x1b'), std::string::npos) << r->err;
    EXPECT_EQ(r->err.find('\x07'), std::string::npos) << r->err;
    EXPECT_EQ(r->err.find('\xff'), std::string::npos) << r->err;
  }
}

}  // namespace
