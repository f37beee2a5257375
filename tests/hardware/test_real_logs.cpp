// The reader on real third-party recordings (../shared/data/real, see its README.md). The
// expected counts were checked independently with awk and grep on the files themselves; the
// expected values are the first rows converted by hand. Tests skip where the folder is absent.
#include "csv_test_support.hpp"
#include "real_data.hpp"

#include <gtest/gtest.h>

#include <imucal/hardware/sample_file.hpp>
#include <imucal/hardware/units.hpp>

namespace imucal::hw {
namespace {

using test::withColumns;

constexpr auto kAccel = static_cast<std::uint8_t>(Channel::accel);
constexpr auto kGyro = static_cast<std::uint8_t>(Channel::gyro);
constexpr auto kMag = static_cast<std::uint8_t>(Channel::mag);
constexpr auto kTime = static_cast<std::uint8_t>(Channel::time);

CsvOptions preset(const char* device, std::initializer_list<const char*> columns, bool skip_bad) {
  CsvOptions o = withColumns(columns, Units::raw);
  o.scale = *devicePreset(device);
  o.skip_bad = skip_bad;
  return o;
}

// mpu9250-xzhou-2020/part8_tumble_mag_2min.csv: 4684 CRLF rows, the last one truncated (`33,2,`).
TEST(RealMpu9250MagTumble, SkipBadKeeps4683SamplesAndCountsTheTruncatedLastLine) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "mpu9250-xzhou-2020/part8_tumble_mag_2min.csv");
  const auto r = readSampleCsv(path, preset("mpu9250", {"mx", "my", "mz"}, true));
  ASSERT_TRUE(r.ok()) << r.error().describe();
  EXPECT_EQ(r->samples.size(), 4683U);
  EXPECT_EQ(r->channels, kMag);
  EXPECT_EQ(r->drops.malformed, 1U);
  EXPECT_EQ(r->drops.malformed_lines, std::vector<std::size_t>{4684});
  EXPECT_EQ(r->drops.summary(), "dropped 1 malformed (line 4684)");
  // First row 129,285,-75 counts × 0.15 µT/LSB.
  EXPECT_NEAR(r->samples.front().mag_uT.x(), 19.35, 1e-12);
  EXPECT_NEAR(r->samples.front().mag_uT.y(), 42.75, 1e-12);
  EXPECT_NEAR(r->samples.front().mag_uT.z(), -11.25, 1e-12);
}

TEST(RealMpu9250MagTumble, WithoutSkipBadStopsAtLine4684) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "mpu9250-xzhou-2020/part8_tumble_mag_2min.csv");
  const auto r = readSampleCsv(path, preset("mpu9250", {"mx", "my", "mz"}, false));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, CsvError::Code::malformed_line);
  EXPECT_EQ(r.error().line, 4684U);
  EXPECT_EQ(r.error().describe(), path.string() + ":4684: expected 3 values, found 2");
}

// part8_tumble_accel_3min.csv: 6355 rows, 24 with a component at 32767 or -32768.
TEST(RealMpu9250AccelTumble, Drops24SaturatedRows) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "mpu9250-xzhou-2020/part8_tumble_accel_3min.csv");
  const auto r = readSampleCsv(path, preset("mpu9250", {"ax", "ay", "az"}, false));
  ASSERT_TRUE(r.ok()) << r.error().describe();
  EXPECT_EQ(r->drops.saturated, 24U);
  EXPECT_EQ(r->samples.size(), 6355U - 24U);
  EXPECT_EQ(r->drops.summary(), "dropped 24 saturated");
  EXPECT_EQ(r->samples.front().accel_g.x(), 1240.0 / 16384.0);  // first row 1240,808,17168
  EXPECT_EQ(r->samples.front().accel_g.z(), 17168.0 / 16384.0);
}

// GYRO_1HR.csv: one hour at 50 Hz, 180001 rows, read sample by sample in constant memory.
TEST(RealMpu9250GyroHour, StreamsAllRowsOneAtATime) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "mpu9250-xzhou-2020/GYRO_1HR.csv");
  auto opened = SampleCsvReader::open(path, preset("mpu9250", {"gx", "gy", "gz"}, false));
  ASSERT_TRUE(opened.ok()) << opened.error().describe();
  SampleCsvReader reader = std::move(opened).value();
  std::size_t n = 0;
  double first_gx = 0.0;
  for (;;) {
    auto s = reader.next();
    ASSERT_TRUE(s.ok()) << s.error().describe();
    if (!s.value()) break;
    if (n == 0) first_gx = s.value()->gyro_dps.x();
    ++n;
  }
  EXPECT_EQ(n, 180001U);
  EXPECT_EQ(reader.drops().summary(), "dropped nothing");
  EXPECT_EQ(first_gx, -392.0 / 131.0);
}

// icm20948-jsantiago-2021/Lab3_part8_tumble1.csv: a PuTTY banner, then 51884 rows of
// `ax,ay,az, ,mx,my,mz`; 65 rows have an accel component at 32767 or -32768.
TEST(RealIcm20948Tumble, BannerIsPreambleBlankColumnIsIgnoredAnd65RowsSaturate) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "icm20948-jsantiago-2021/Lab3_part8_tumble1.csv");
  const auto r = readSampleCsv(path, preset("icm20948", {"ax", "ay", "az", "_", "mx", "my", "mz"}, false));
  ASSERT_TRUE(r.ok()) << r.error().describe();
  EXPECT_EQ(r->channels, kAccel | kMag);
  EXPECT_EQ(r->drops.preamble, 1U);
  EXPECT_EQ(r->drops.saturated, 65U);
  EXPECT_EQ(r->samples.size(), 51884U - 65U);
  EXPECT_EQ(r->drops.summary(), "dropped 65 saturated, 1 preamble");
  // First data row 132,7516,-14652, ,174,183,-331.
  EXPECT_EQ(r->samples.front().accel_g.x(), 132.0 / 16384.0);
  EXPECT_NEAR(r->samples.front().mag_uT.x(), 26.1, 1e-12);  // 174 × 0.15 µT
}

// mpu9250-jayala-2020/putty.csv: 500 rows of `gx,gy,gz,t_ms`, then the student's mean row.
TEST(RealMpu9250PuttyGyro, SummaryRowIsMalformedInRawUnits) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "mpu9250-jayala-2020/putty.csv");
  const auto strict = readSampleCsv(path, preset("mpu9250", {"gx", "gy", "gz", "t_ms"}, false));
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.error().line, 501U);
  EXPECT_EQ(strict.error().message, "not an integer count (raw units) in column gx: '92.958'");

  const auto r = readSampleCsv(path, preset("mpu9250", {"gx", "gy", "gz", "t_ms"}, true));
  ASSERT_TRUE(r.ok()) << r.error().describe();
  EXPECT_EQ(r->samples.size(), 500U);
  EXPECT_EQ(r->channels, kGyro | kTime);
  EXPECT_EQ(r->drops.summary(), "dropped 1 malformed (line 501)");
  EXPECT_EQ(r->samples.front().t_ns, 21'000'000);  // first row 96,314,214,21
  EXPECT_EQ(r->samples.front().gyro_dps.x(), 96.0 / 131.0);
  EXPECT_EQ(r->samples.back().t_ns, 10'001'000'000);  // last sample row ...,10001
}

// bno055-hhuan-2025/AccelMagTumbleNoCal.csv: Teleplot export, header
// `timestamp(ms),Accel_x,...,Mag_z,`, quoted values, 3256 complete rows, a partial last row.
TEST(RealBno055Teleplot, HeaderMapsCaseInsensitivelyAndPartialLastRowIsMalformed) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "bno055-hhuan-2025/AccelMagTumbleNoCal.csv");
  CsvOptions o;
  o.scale = *devicePreset("bno055");
  o.skip_bad = true;
  const auto r = readSampleCsv(path, o);
  ASSERT_TRUE(r.ok()) << r.error().describe();
  EXPECT_EQ(r->channels, kTime | kAccel | kMag);
  EXPECT_EQ(r->samples.size(), 3256U);
  EXPECT_EQ(r->drops.summary(), "dropped 1 malformed (line 3258)");
  // Row 2: "0","191","107","1070","581","349","-1161": 1 mg/LSB and 16 LSB/µT.
  const Sample& s0 = r->samples.front();
  EXPECT_EQ(s0.t_ns, 0);
  EXPECT_EQ(s0.accel_g.x(), 0.191);
  EXPECT_EQ(s0.accel_g.z(), 1.07);
  EXPECT_EQ(s0.mag_uT.x(), 36.3125);
  EXPECT_EQ(s0.mag_uT.z(), -72.5625);
  // The header says ms (the README notes the values are really seconds); the reader follows
  // the header: "0.044" ms is 44000 ns.
  EXPECT_EQ(r->samples[1].t_ns, 44'000);

  o.skip_bad = false;
  const auto strict = readSampleCsv(path, o);
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.error().line, 3258U);
  EXPECT_EQ(strict.error().message, "expected 7 values, found 2");
}

// bno055-jrevino-2022/Gyro1hr_data.csv: 180052 rows; lines 47-52 are `,,`; lines 1 and 53 are
// 0,0,0; no final newline. 180046 numeric rows, 2 of them all-zero.
TEST(RealBno055GyroHour, SeparatorOnlyLinesAreEmptyAndZeroRowsAreDropped) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "bno055-jrevino-2022/Gyro1hr_data.csv");
  const auto r = readSampleCsv(path, preset("bno055", {"gx", "gy", "gz"}, false));
  ASSERT_TRUE(r.ok()) << r.error().describe();
  EXPECT_EQ(r->drops.empty, 6U);
  EXPECT_EQ(r->drops.zero, 2U);
  EXPECT_EQ(r->samples.size(), 180044U);
  EXPECT_EQ(r->drops.summary(), "dropped 2 all-zero, 6 empty");
  // First kept row (line 2) 1,-48,-11 at 16 LSB per deg/s.
  EXPECT_EQ(r->samples.front().gyro_dps, Vec3(0.0625, -3.0, -0.6875));
  // Last row (no newline) -4,5,2.
  EXPECT_EQ(r->samples.back().gyro_dps, Vec3(-0.25, 0.3125, 0.125));
}

// bno055-jsickafoose-2022/AccelUncal.csv: 2560 rows separated by `, `, accel in mg.
TEST(RealBno055AccelCommaSpace, CommaSpaceSeparatedRowsAllRead) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "bno055-jsickafoose-2022/AccelUncal.csv");
  const auto r = readSampleCsv(path, preset("bno055", {"ax", "ay", "az"}, false));
  ASSERT_TRUE(r.ok()) << r.error().describe();
  EXPECT_EQ(r->samples.size(), 2560U);
  EXPECT_EQ(r->drops.summary(), "dropped nothing");
  EXPECT_EQ(r->samples.front().accel_g, Vec3(-0.019, -0.038, 0.995));
}

// ext-ckexplorer-2023/acc_log.csv: header `ax,ay,az`, 16000 rows in g (engineering units).
TEST(RealEngineeringLog, HeaderFileInGReadsAllRows) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "ext-ckexplorer-2023/acc_log.csv");
  const auto r = readSampleCsv(path, {});
  ASSERT_TRUE(r.ok()) << r.error().describe();
  EXPECT_EQ(r->samples.size(), 16000U);
  EXPECT_EQ(r->channels, kAccel);
  EXPECT_EQ(r->samples.front().accel_g, Vec3(-0.020752, -0.14209, -0.972778));
}

// icm20948-jsantiago-2021/Lab3_part4_a_X_o+.csv: a PuTTY banner, 4 blank lines, then 1000
// single-column accel X counts of a two-point capture (mean 16592.9 counts by awk).
TEST(RealIcm20948TwoPointCapture, SingleAxisColumnReadsWithPartialAxes) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "icm20948-jsantiago-2021/Lab3_part4_a_X_o+.csv");
  CsvOptions o = preset("icm20948", {"ax"}, false);
  EXPECT_FALSE(readSampleCsv(path, o).ok()) << "a lone axis is refused unless asked for";
  o.partial_axes = true;
  const auto r = readSampleCsv(path, o);
  ASSERT_TRUE(r.ok()) << r.error().describe();
  ASSERT_EQ(r->samples.size(), 1000U);
  EXPECT_EQ(r->channels, kAccel);
  EXPECT_EQ(r->drops.preamble, 1U);
  EXPECT_EQ(r->drops.empty, 4U);
  double sum = 0;
  for (const Sample& s : r->samples) {
    sum += s.accel_g.x();
    EXPECT_EQ(s.accel_g.y(), 0.0);
  }
  EXPECT_NEAR(sum / 1000.0, 16592.9 / 16384.0, 1e-4);
}

}  // namespace
}  // namespace imucal::hw
