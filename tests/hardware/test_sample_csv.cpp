// Specification of the sample CSV reader and writer on small synthetic files: one rule a test.
#include "csv_test_support.hpp"

#include <gtest/gtest.h>

#include <imucal/hardware/line_parser.hpp>
#include <imucal/hardware/sample_file.hpp>
#include <imucal/hardware/units.hpp>

#include <cmath>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace imucal::hw {
namespace {

using test::withColumns;
using test::writeTempFile;

constexpr auto kAccel = static_cast<std::uint8_t>(Channel::accel);
constexpr auto kGyro = static_cast<std::uint8_t>(Channel::gyro);
constexpr auto kMag = static_cast<std::uint8_t>(Channel::mag);
constexpr auto kTime = static_cast<std::uint8_t>(Channel::time);
constexpr auto kTemp = static_cast<std::uint8_t>(Channel::temp);

SampleLog readOk(const std::string& content, const CsvOptions& options) {
  const auto r = readSampleCsv(writeTempFile(content), options);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().describe());
  return r.ok() ? r.value() : SampleLog{};
}

CsvError readError(const std::string& content, const CsvOptions& options) {
  const auto r = readSampleCsv(writeTempFile(content), options);
  EXPECT_FALSE(r.ok()) << "expected an error";
  return r.ok() ? CsvError{} : r.error();
}

// --- Header and column names -----------------------------------------------------------------

TEST(SampleCsvHeader, NamesAnySubsetOfColumnsInAnyOrder) {
  const SampleLog log = readOk("mz,mx,my\n1,2,3\n", {});
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.channels, kMag);
  EXPECT_EQ(log.samples[0].mag_uT.x(), 2.0);
  EXPECT_EQ(log.samples[0].mag_uT.y(), 3.0);
  EXPECT_EQ(log.samples[0].mag_uT.z(), 1.0);
}

TEST(SampleCsvHeader, IgnoresUnknownExtraColumns) {
  const SampleLog log = readOk("index,ax,ay,az,comment\n7,0.1,0.2,0.3,hello\n", {});
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.channels, kAccel);
  EXPECT_EQ(log.samples[0].accel_g.x(), 0.1);
}

TEST(SampleCsvHeader, NamesAreCaseInsensitiveWithSpacesAndQuotesStripped) {
  const SampleLog log = readOk(" \"AX\" , Ay ,'az'\n0.1,0.2,0.3\n", {});
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.samples[0].accel_g.z(), 0.3);
}

TEST(SampleCsvHeader, AcceptsUnambiguousLongSpellings) {
  EXPECT_EQ(columnFromHeaderName("Accel_x"), Column::ax);
  EXPECT_EQ(columnFromHeaderName("acc_y"), Column::ay);
  EXPECT_EQ(columnFromHeaderName("Gyro_z"), Column::gz);
  EXPECT_EQ(columnFromHeaderName("MAG X"), Column::mx);
  EXPECT_EQ(columnFromHeaderName("timestamp(ms)"), Column::t_ms);
  EXPECT_EQ(columnFromHeaderName("time [s]"), Column::t);
  EXPECT_EQ(columnFromHeaderName("temperature"), Column::temp);
  EXPECT_EQ(columnFromHeaderName("ax(mg)"), std::nullopt);  // a unit we would have to guess
  EXPECT_EQ(columnFromHeaderName("pressure"), std::nullopt);
}

TEST(SampleCsvHeader, SensorWithOnlySomeAxesIsAnError) {
  const CsvError e = readError("t,ax,ay\n1,2,3\n", {});
  EXPECT_EQ(e.code, CsvError::Code::bad_columns);
  EXPECT_EQ(e.line, 1U);
  EXPECT_NE(e.message.find("accel needs all three of ax, ay, az; found only ax, ay"), std::string::npos)
      << e.message;
}

TEST(SampleCsvHeader, WithoutAnyKnownColumnIsAnErrorThatSuggestsColumns) {
  const CsvError e = readError("129,285,-75\n", {});
  EXPECT_EQ(e.code, CsvError::Code::bad_columns);
  EXPECT_NE(e.message.find("no known column"), std::string::npos) << e.message;
  EXPECT_NE(e.message.find("--columns"), std::string::npos) << e.message;
}

TEST(SampleCsvHeader, ColumnNamedTwiceIsAnError) {
  const CsvError e = readError("ax,ay,az,ax\n1,2,3,4\n", {});
  EXPECT_EQ(e.code, CsvError::Code::bad_columns);
  EXPECT_NE(e.message.find("named twice"), std::string::npos) << e.message;
}

TEST(SampleCsvHeader, EmptyFileHasNoHeader) {
  const CsvError e = readError("# only a comment\n\n", {});
  EXPECT_EQ(e.code, CsvError::Code::no_header);
}

TEST(SampleCsvColumns, UnknownColumnNameIsAnError) {
  const CsvError e = readError("1,2,3\n", withColumns({"ax", "ay", "aq"}));
  EXPECT_EQ(e.code, CsvError::Code::bad_columns);
  EXPECT_NE(e.message.find("unknown column 'aq'"), std::string::npos) << e.message;
}

TEST(SampleCsvColumns, UnderscoreAndDashIgnoreAColumn) {
  const SampleLog log = readOk("9,1,2,3,8\n", withColumns({"_", "gx", "gy", "gz", "-"}));
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.channels, kGyro);
  EXPECT_EQ(log.samples[0].gyro_dps.x(), 1.0);
}

TEST(SampleCsvColumns, ListSplitsAtCommasAndTrims) {
  EXPECT_EQ(splitColumnList("ax, ay ,az,_"), (std::vector<std::string>{"ax", "ay", "az", "_"}));
  EXPECT_TRUE(splitColumnList("").empty());
}

// --- Line syntax -------------------------------------------------------------------------------

TEST(SampleCsvLines, HashLinesAreComments) {
  const SampleLog log = readOk("# logged by hand\n1,2,3\n  # aside\n4,5,6\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(log.samples.size(), 2U);
  EXPECT_EQ(log.drops.summary(), "dropped nothing");
}

TEST(SampleCsvLines, CrlfAndLfEndingsReadTheSame) {
  const SampleLog lf = readOk("1,2,3\n4,5,6\n", withColumns({"mx", "my", "mz"}));
  const SampleLog crlf = readOk("1,2,3\r\n4,5,6\r\n", withColumns({"mx", "my", "mz"}));
  ASSERT_EQ(crlf.samples.size(), 2U);
  EXPECT_EQ(crlf.samples[1].mag_uT, lf.samples[1].mag_uT);
}

TEST(SampleCsvLines, LastLineWithoutNewlineIsRead) {
  const SampleLog log = readOk("1,2,3\n4,5,6", withColumns({"mx", "my", "mz"}));
  ASSERT_EQ(log.samples.size(), 2U);
  EXPECT_EQ(log.samples[1].mag_uT.z(), 6.0);
}

TEST(SampleCsvLines, CommaSemicolonSpaceTabAndCommaSpaceSeparate) {
  const SampleLog log = readOk("1,2,3\n1;2;3\n1 2 3\n1\t2\t3\n1, 2, 3\n   1   2 \t 3  \n",
                               withColumns({"mx", "my", "mz"}));
  ASSERT_EQ(log.samples.size(), 6U);
  for (const Sample& s : log.samples) EXPECT_EQ(s.mag_uT, Vec3(1, 2, 3));
}

TEST(SampleCsvLines, QuotedValuesAreRead) {
  const SampleLog log = readOk("\"1\",\"-2\",\" 3 \"\n", withColumns({"mx", "my", "mz"}));
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.samples[0].mag_uT, Vec3(1, -2, 3));
}

TEST(SampleCsvLines, LeadingPlusSignIsAccepted) {
  const SampleLog log = readOk("+1,+2.5,-3\n", withColumns({"mx", "my", "mz"}));
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.samples[0].mag_uT, Vec3(1, 2.5, -3));
}

TEST(SampleCsvLines, TrailingEmptyFieldsAndExtraFieldsAreIgnored) {
  const SampleLog log = readOk("1,2,3,\n1,2,3,,,\n1,2,3,99,not-a-number\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(log.samples.size(), 3U);
}

TEST(SampleCsvLines, EmptyAndSeparatorOnlyLinesAreCountedAsEmpty) {
  const SampleLog log = readOk("1,2,3\n\n,,\n \t \n;\n4,5,6\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(log.samples.size(), 2U);
  EXPECT_EQ(log.drops.empty, 4U);
  EXPECT_EQ(log.drops.malformed, 0U);
}

TEST(SampleCsvLines, LeadingBannerIsPreambleWhenColumnsAreGiven) {
  const SampleLog log =
      readOk("=~=~=~=~= PuTTY log 2021.05.17 13:47:03 =~=~=~=,,,,,,\nax,ay,az\n1,2,3\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.drops.preamble, 2U);
  EXPECT_EQ(log.drops.summary(), "dropped 2 preamble");
}

TEST(SampleCsvLines, UnitsRowAfterHeaderIsPreamble) {
  const SampleLog log = readOk("ax,ay,az\ng,g,g\n0.1,0.2,0.3\n", {});
  EXPECT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.drops.preamble, 1U);
}

TEST(SampleCsvLines, NonNumericLineAfterDataIsMalformed) {
  const CsvError e = readError("1,2,3\nax,ay,az\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(e.code, CsvError::Code::malformed_line);
  EXPECT_EQ(e.line, 2U);
  EXPECT_EQ(e.message, "not a number: 'ax'");
}

TEST(SampleCsvLines, ByteOrderMarkBeforeHeaderIsIgnored) {
  const SampleLog log = readOk("\xEF\xBB\xBF" "ax,ay,az\n0.1,0.2,0.3\n", {});
  EXPECT_EQ(log.samples.size(), 1U);
}

// --- Malformed lines ---------------------------------------------------------------------------

TEST(SampleCsvMalformed, TruncatedLineNamesExpectedAndFoundCounts) {
  const CsvError e = readError("1,2,3\n33,2,\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(e.code, CsvError::Code::malformed_line);
  EXPECT_EQ(e.line, 2U);
  EXPECT_EQ(e.message, "expected 3 values, found 2");
}

TEST(SampleCsvMalformed, ErrorDescribesFileAndLine) {
  const auto path = writeTempFile("1,2,3\n4,5,6\n7,abc,9\n");
  const auto r = readSampleCsv(path, withColumns({"mx", "my", "mz"}));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().describe(), path.string() + ":3: not a number in column my: 'abc'");
}

TEST(SampleCsvMalformed, BlankNamedFieldIsMalformed) {
  const CsvError e = readError("1,,3\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(e.message, "blank value in column my");
}

TEST(SampleCsvMalformed, MissingFieldIsMalformed) {
  const CsvError e = readError("1 2\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(e.message, "expected 3 values, found 2");
}

TEST(SampleCsvMalformed, NanAndInfAreMalformed) {
  CsvOptions o = withColumns({"mx", "my", "mz"});
  o.skip_bad = true;
  const SampleLog log = readOk("1,2,3\n1,nan,3\ninf,2,3\n1,2,-Infinity\n1,2,1e999\n", o);
  EXPECT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.drops.malformed, 4U);
  for (const Sample& s : log.samples) EXPECT_TRUE(s.mag_uT.allFinite());
}

TEST(SampleCsvMalformed, NanInTheFirstFieldOfTheFirstLineIsMalformedNotPreamble) {
  // Before the first sample, a line whose first field is not a number is a banner (preamble);
  // nan and inf are numbers that are not finite: the line is malformed, with its column.
  const CsvError e = readError("t,ax,ay,az\nnan,0,0,1\n", {});
  EXPECT_EQ(e.line, 2U);
  EXPECT_EQ(e.message, "not a finite number in column t: 'nan'");
  EXPECT_EQ(readError("-INF,0,0\n", withColumns({"ax", "ay", "az"})).message,
            "not a finite number in column ax: '-INF'");
  // A banner that merely begins with those letters stays a banner.
  const SampleLog log = readOk("info: board v1\n0,0,1\n", withColumns({"ax", "ay", "az"}));
  EXPECT_EQ(log.drops.preamble, 1U);
  EXPECT_EQ(log.samples.size(), 1U);
}

TEST(SampleCsvMalformed, TrailingGarbageInANumberIsMalformed) {
  const CsvError e = readError("1,2,3\n1,2,3x\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(e.message, "not a number in column mz: '3x'");
}

TEST(SampleCsvMalformed, NonIntegerCountInRawUnitsIsMalformed) {
  const CsvError e = readError("96,314,214\n92.958,327.11,222.946,\n", withColumns({"gx", "gy", "gz"}, Units::raw));
  EXPECT_EQ(e.line, 2U);
  EXPECT_EQ(e.message, "not an integer count (raw units) in column gx: '92.958'");
}

TEST(SampleCsvMalformed, SkipBadCountsAndListsTheLines) {
  CsvOptions o = withColumns({"mx", "my", "mz"});
  o.skip_bad = true;
  const SampleLog log = readOk("1,2,3\nx\n4,5,6\n1,2\n7,8,9\n", o);
  EXPECT_EQ(log.samples.size(), 3U);
  EXPECT_EQ(log.drops.malformed, 2U);
  EXPECT_EQ(log.drops.malformed_lines, (std::vector<std::size_t>{2, 4}));
  EXPECT_EQ(log.drops.summary(), "dropped 2 malformed (lines 2, 4)");
}

TEST(SampleCsvMalformed, OverlongLineIsAnError) {
  const std::string huge(std::size_t{3} << 20U, '1');
  const CsvError e = readError("1,2,3\n" + huge + "\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(e.code, CsvError::Code::line_too_long);
  EXPECT_EQ(e.line, 2U);
}

TEST(SampleCsvMalformed, MissingFileIsAnOpenError) {
  const auto r = readSampleCsv("/nonexistent/imucal/none.csv", withColumns({"mx", "my", "mz"}));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, CsvError::Code::open_failed);
  EXPECT_NE(r.error().describe().find("/nonexistent/imucal/none.csv"), std::string::npos);
}

// --- Saturation and all-zero rows --------------------------------------------------------------

TEST(SampleCsvSaturation, RawCountsOnTheInt16RailsAreDropped) {
  const SampleLog log = readOk("32767,0,100\n-32768,0,100\n32766,0,100\n-32767,0,100\n",
                               withColumns({"ax", "ay", "az"}, Units::raw));
  EXPECT_EQ(log.drops.saturated, 2U);
  ASSERT_EQ(log.samples.size(), 2U);
  EXPECT_EQ(log.samples[0].accel_g.x(), 32766.0 / 16384.0);
}

TEST(SampleCsvSaturation, EngineeringValuesAtTheRangeAreDropped) {
  const SampleLog accel = readOk("2.0,0,0\n-2.5,0,0\n1.999,0,0\n", withColumns({"ax", "ay", "az"}));
  EXPECT_EQ(accel.drops.saturated, 2U);
  EXPECT_EQ(accel.samples.size(), 1U);
  const SampleLog gyro = readOk("250,0,0\n0,-249.9,0\n", withColumns({"gx", "gy", "gz"}));
  EXPECT_EQ(gyro.drops.saturated, 1U);
  const SampleLog mag = readOk("4912,0,0\n0,0,-4911.9\n", withColumns({"mx", "my", "mz"}));
  EXPECT_EQ(mag.drops.saturated, 1U);
}

TEST(SampleCsvSaturation, FollowsTheConfiguredRange) {
  CsvOptions o = withColumns({"gx", "gy", "gz"});
  o.scale.gyro_range_dps = 2000;
  const SampleLog log = readOk("250,0,0\n1999,0,0\n2000,0,0\n", o);
  EXPECT_EQ(log.samples.size(), 2U);
  EXPECT_EQ(log.drops.saturated, 1U);
}

TEST(SampleCsvSaturation, FourteenBitMagnetometerSaturatesAt8190) {
  CsvOptions o = withColumns({"mx", "my", "mz"}, Units::raw);
  o.scale.mag_bits = 14;
  const SampleLog log = readOk("8189,1,1\n8190,1,1\n1,-8190,1\n", o);
  EXPECT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.drops.saturated, 2U);
}

TEST(SampleCsvSaturation, ExplicitScaleClipsAtTheRangeInCounts) {
  CsvOptions o;
  o.columns = {"ax", "ay", "az"};
  o.scale = *devicePreset("bno055");  // 1000 LSB/g at ±4 g
  const SampleLog log = readOk("3999,0,0\n4000,0,0\n0,0,-4000\n", o);
  EXPECT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.drops.saturated, 2U);
}

TEST(SampleCsvZero, RowWithEverySensorComponentZeroIsDropped) {
  const SampleLog log = readOk("t,ax,ay,az,mx,my,mz\n1.0,0,0,0,0,0,0\n2.0,0,0,0,0,0,1\n", {});
  EXPECT_EQ(log.drops.zero, 1U);
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.samples[0].mag_uT.z(), 1.0);
  EXPECT_EQ(log.drops.summary(), "dropped 1 all-zero");
}

TEST(SampleCsvZero, KeepZeroRowsKeepsThemAsSamples) {
  // A BNO055 gyro at rest reads 0 counts on every axis now and then: real readings.
  CsvOptions o;
  o.keep_zero_rows = true;
  const SampleLog log = readOk("t,gx,gy,gz\n1.0,0,0,0\n2.0,0,0,1\n", o);
  EXPECT_EQ(log.drops.zero, 0U);
  ASSERT_EQ(log.samples.size(), 2U);
  EXPECT_EQ(log.samples[0].gyro_dps, Vec3::Zero());
}

// --- Units and time ----------------------------------------------------------------------------

TEST(SampleCsvUnits, RawAccelCountsFollowTheFullScaleTable) {
  for (const auto& [range, counts_per_g] : std::vector<std::pair<int, int>>{{2, 16384}, {4, 8192}, {8, 4096}, {16, 2048}}) {
    CsvOptions o = withColumns({"ax", "ay", "az"}, Units::raw);
    o.scale.accel_range_g = range;
    const SampleLog log = readOk(std::to_string(counts_per_g) + ",0,0\n", o);
    ASSERT_EQ(log.samples.size(), 1U) << range;
    EXPECT_EQ(log.samples[0].accel_g.x(), 1.0) << range;
  }
}

TEST(SampleCsvUnits, RawGyroCountsFollowTheFullScaleTable) {
  // 131 LSB per deg/s at ±250, 65.5 at ±500, 32.8 at ±1000, 16.4 at ±2000.
  for (const auto& [range, lsb] : std::vector<std::pair<int, double>>{{250, 131.0}, {500, 65.5}, {1000, 32.8}, {2000, 16.4}}) {
    CsvOptions o = withColumns({"gx", "gy", "gz"}, Units::raw);
    o.scale.gyro_range_dps = range;
    const SampleLog log = readOk("1312,0,0\n", o);
    ASSERT_EQ(log.samples.size(), 1U) << range;
    EXPECT_NEAR(log.samples[0].gyro_dps.x(), 1312.0 / lsb, 1e-12) << range;
  }
}

TEST(SampleCsvUnits, RawMagCountsUseTheAk8963Resolution) {
  const SampleLog b16 = readOk("129,285,-75\n", withColumns({"mx", "my", "mz"}, Units::raw));
  ASSERT_EQ(b16.samples.size(), 1U);
  EXPECT_NEAR(b16.samples[0].mag_uT.x(), 19.35, 1e-12);  // 129 × 0.15 µT
  EXPECT_NEAR(b16.samples[0].mag_uT.z(), -11.25, 1e-12);
  CsvOptions o = withColumns({"mx", "my", "mz"}, Units::raw);
  o.scale.mag_bits = 14;
  const SampleLog b14 = readOk("129,285,-75\n", o);
  EXPECT_NEAR(b14.samples[0].mag_uT.x(), 77.4, 1e-12);  // 129 × 0.6 µT
}

TEST(SampleCsvUnits, ExplicitLsbOverridesTheTables) {
  CsvOptions o = withColumns({"ax", "ay", "az", "mx", "my", "mz"}, Units::raw);
  o.scale.accel_lsb_per_g = 1000.0;
  o.scale.mag_lsb_per_uT = 16.0;
  const SampleLog log = readOk("191,107,1070,581,349,-1161\n", o);
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.samples[0].accel_g.x(), 0.191);
  EXPECT_EQ(log.samples[0].mag_uT.x(), 36.3125);  // 581 / 16
}

TEST(SampleCsvUnits, TemperatureAndTimeStayInTheirUnitsInRawFiles) {
  const SampleLog log = readOk("2.5,16384,0,0,36.5\n", withColumns({"t", "ax", "ay", "az", "temp"}, Units::raw));
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_EQ(log.channels, kTime | kAccel | kTemp);
  EXPECT_EQ(log.samples[0].t_ns, 2'500'000'000);
  EXPECT_EQ(log.samples[0].temp_c, 36.5);
}

TEST(SampleCsvTime, SecondsBecomeNanoseconds) {
  const SampleLog log = readOk("t,ax,ay,az\n1e-3,0,0,1\n1.5,0,0,1\n1234.567890123,0,0,1\n", {});
  ASSERT_EQ(log.samples.size(), 3U);
  EXPECT_TRUE(log.samples[0].has(Channel::time));
  EXPECT_EQ(log.samples[0].t_ns, 1'000'000);
  EXPECT_EQ(log.samples[1].t_ns, 1'500'000'000);
  EXPECT_EQ(log.samples[2].t_ns, 1'234'567'890'123);
}

TEST(SampleCsvTime, MillisecondsBecomeNanoseconds) {
  const SampleLog log = readOk("0.044,0,0,1\n20,0,0,1\n", withColumns({"t_ms", "ax", "ay", "az"}));
  ASSERT_EQ(log.samples.size(), 2U);
  EXPECT_EQ(log.samples[0].t_ns, 44'000);
  EXPECT_EQ(log.samples[1].t_ns, 20'000'000);
}

TEST(SampleCsvLines, DecimalCommasAreMalformedNotSplitIntoOtherValues) {
  // A European spreadsheet export: ';' between values, ',' in them. Split at both, the line held
  // six numbers and its "123" read as a saturated acceleration.
  const CsvError e = readError("ax;ay;az\n0,123;0,456;0,989\n", {});
  EXPECT_EQ(e.line, 2U);
  EXPECT_NE(e.message.find("decimal commas"), std::string::npos) << e.message;
  // Either separator alone stays fine.
  EXPECT_EQ(readOk("ax;ay;az\n0.1;0.2;0.9\n", {}).samples.size(), 1U);
  EXPECT_EQ(readOk("ax,ay,az\n0.1,0.2,0.9\n", {}).samples.size(), 1U);
}

TEST(SampleCsvTime, TimeGoingBackIsMalformedNamingBothLinesAndEqualStampsAreKept) {
  // Line 4 holds a corrupt stamp (1e8 s); line 5 goes back from it.
  const std::string text = "t,ax,ay,az\n0.01,0,0,1\n0.01,0,0,1\n1e8,0,0,1\n0.03,0,0,1\n0.04,0,0,1\n";
  const CsvError e = readError(text, {});
  EXPECT_EQ(e.line, 5U);
  EXPECT_NE(e.message.find("time goes back"), std::string::npos) << e.message;
  EXPECT_NE(e.message.find("on line 4"), std::string::npos) << e.message;
  CsvOptions skip;
  skip.skip_bad = true;  // every line below the corrupt stamp is then dropped, and counted
  const SampleLog kept = readOk(text, skip);
  ASSERT_EQ(kept.samples.size(), 3U);
  EXPECT_EQ(kept.samples[1].t_ns, kept.samples[0].t_ns);  // equal stamps (a ms-resolution logger)
  EXPECT_EQ(kept.drops.malformed, 2U);
  EXPECT_EQ(kept.drops.malformed_lines, (std::vector<std::size_t>{5, 6}));
}

TEST(SampleCsvTime, AbsentWithoutATimeColumn) {
  const SampleLog log = readOk("0,0,1\n", withColumns({"ax", "ay", "az"}));
  ASSERT_EQ(log.samples.size(), 1U);
  EXPECT_FALSE(log.samples[0].has(Channel::time));
}

TEST(SampleCsvTime, BeyondTheInt64NanosecondRangeIsMalformed) {
  const CsvError e = readError("1e11,0,0,1\n", withColumns({"t", "ax", "ay", "az"}));
  EXPECT_EQ(e.message, "number out of range in column t: '1e11'");
}

// --- Options -----------------------------------------------------------------------------------

TEST(ScaleOptions, ValidateSaysWhyARangeIsWrong) {
  ScaleOptions o;
  EXPECT_EQ(o.validate(), std::nullopt);
  o.accel_range_g = 3;
  EXPECT_EQ(o.validate(), "accel range must be 2, 4, 8 or 16 g (got 3)");
  o = {};
  o.gyro_range_dps = 300;
  EXPECT_EQ(o.validate(), "gyro range must be 250, 500, 1000 or 2000 deg/s (got 300)");
  o = {};
  o.mag_bits = 12;
  EXPECT_EQ(o.validate(), "mag bits must be 14 or 16 (got 12)");
  o = {};
  o.gyro_lsb_per_dps = -1.0;
  EXPECT_EQ(o.validate(), "gyro LSB per deg/s must be positive and finite");
}

TEST(ScaleOptions, ReaderRejectsInvalidOptions) {
  CsvOptions o = withColumns({"ax", "ay", "az"});
  o.scale.accel_range_g = 3;
  EXPECT_EQ(readError("1,2,3\n", o).code, CsvError::Code::bad_options);
}

TEST(ScaleOptions, DevicePresetsNameTheSensors) {
  const auto mpu = devicePreset("mpu9250");
  const auto icm = devicePreset("ICM20948");
  const auto bno = devicePreset("bno055");
  ASSERT_TRUE(mpu && icm && bno);
  EXPECT_EQ(mpu->units, Units::raw);
  EXPECT_EQ(icm->accel_range_g, mpu->accel_range_g);
  EXPECT_EQ(icm->mag_bits, 16);
  EXPECT_FALSE(icm->mag_lsb_per_uT.has_value());  // AK09916: 0.15 µT/LSB like the AK8963
  EXPECT_EQ(bno->accel_lsb_per_g, 1000.0);
  EXPECT_EQ(bno->gyro_lsb_per_dps, 16.0);
  EXPECT_EQ(bno->mag_lsb_per_uT, 16.0);
  EXPECT_EQ(bno->validate(), std::nullopt);
  EXPECT_EQ(devicePreset("lsm9ds1"), std::nullopt);
}

TEST(DropCounts, SummaryIsOneLine) {
  DropCounts d;
  EXPECT_EQ(d.summary(), "dropped nothing");
  d.saturated = 24;
  d.malformed = 1;
  d.malformed_lines = {4684};
  EXPECT_EQ(d.summary(), "dropped 24 saturated, 1 malformed (line 4684)");
  d.malformed = 9;
  d.malformed_lines = {1, 2, 3, 4, 5};
  d.zero = 2;
  d.empty = 6;
  EXPECT_EQ(d.summary(), "dropped 24 saturated, 2 all-zero, 9 malformed (lines 1, 2, 3, 4, 5, ...), 6 empty");
  EXPECT_EQ(d.samples(), 35U);
}

// --- The line parser and the streaming reader --------------------------------------------------

TEST(SampleLineParser, ParsesOneLineWithoutAFile) {
  const auto parser = SampleLineParser::fromColumns(std::vector<std::string>{"mx", "my", "mz"}, {});
  ASSERT_TRUE(parser.ok());
  const ParsedLine ok = parser->parse("1, 2, 3\r");
  EXPECT_EQ(ok.kind, LineKind::sample);
  EXPECT_EQ(ok.sample.mag_uT, Vec3(1, 2, 3));
  EXPECT_EQ(parser->parse("# c").kind, LineKind::comment);
  EXPECT_EQ(parser->parse(",,").kind, LineKind::empty);
  EXPECT_EQ(parser->parse("=~=~").kind, LineKind::text);
  EXPECT_EQ(parser->parse("0,0,0").kind, LineKind::zero);
  EXPECT_EQ(parser->parse("5000,0,0").kind, LineKind::saturated);
  const ParsedLine bad = parser->parse("1,2,");
  EXPECT_EQ(bad.kind, LineKind::malformed);
  EXPECT_EQ(bad.reason, "expected 3 values, found 2");
}

TEST(SampleLineParser, HeaderLayoutReportsItsChannels) {
  const auto parser = SampleLineParser::fromHeader("timestamp(ms),Accel_x,Accel_y,Accel_z,Mag_x,Mag_y,Mag_z,", {});
  ASSERT_TRUE(parser.ok());
  EXPECT_EQ(parser->channels(), kTime | kAccel | kMag);
}

TEST(SampleCsvReader, StreamsAcrossBufferRefills) {
  // About 2.4 MB, so the 1 MiB buffer is refilled mid-line at least twice.
  std::string content;
  constexpr int kRows = 200000;
  for (int i = 0; i < kRows; ++i) content += std::to_string(i % 1000 + 1) + ",-2,3\n";
  auto opened = SampleCsvReader::open(writeTempFile(content), withColumns({"mx", "my", "mz"}, Units::raw));
  ASSERT_TRUE(opened.ok());
  SampleCsvReader reader = std::move(opened).value();
  EXPECT_EQ(reader.channels(), kMag);
  int n = 0;
  double sum_x = 0.0;
  for (;;) {
    auto s = reader.next();
    ASSERT_TRUE(s.ok()) << s.error().describe();
    if (!s.value()) break;
    sum_x += s.value()->mag_uT.x();
    ++n;
  }
  EXPECT_EQ(n, kRows);
  // Σ over 200 cycles of 1..1000 counts × 0.15 µT.
  EXPECT_NEAR(sum_x, 200.0 * 500500.0 * 0.15, 1e-6);
  EXPECT_EQ(reader.line(), static_cast<std::size_t>(kRows));
}

TEST(SampleCsvReader, EstimatesTheRemainingLinesFromFileSizeAndLineLengths) {
  std::string content;
  constexpr int kRows = 100000;
  for (int i = 0; i < kRows; ++i) content += std::to_string(i % 100 + 1) + ",-2,3\n";  // 7-9 bytes
  auto opened = SampleCsvReader::open(writeTempFile(content), withColumns({"mx", "my", "mz"}, Units::raw));
  ASSERT_TRUE(opened.ok());
  SampleCsvReader reader = std::move(opened).value();
  ASSERT_TRUE(reader.next().ok());
  // Lines vary little in length, so a hint within 5 % is expected.
  EXPECT_NEAR(static_cast<double>(reader.estimatedRemainingLines()), kRows - 1.0, 0.05 * kRows);
}

// --- Writer ------------------------------------------------------------------------------------

std::vector<Sample> randomSamples(int n, std::uint8_t channels) {
  std::mt19937_64 rng(20240501);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Sample> out;
  for (int i = 0; i < n; ++i) {
    Sample s;
    s.present = channels;
    s.t_ns = 1'700'000'000'123'456'789 + i * 20'000'003LL;
    s.accel_g = Vec3(u(rng), u(rng), u(rng)) * 1.9;
    s.gyro_dps = Vec3(u(rng), u(rng), u(rng)) * 240.0;
    s.mag_uT = Vec3(u(rng), u(rng), u(rng)) * 60.0;
    s.temp_c = 25.0 + u(rng);
    out.push_back(s);
  }
  return out;
}

TEST(SampleCsvWriter, HeaderNamesTheChannelsAndTimeIsInSeconds) {
  Sample s;
  s.present = kTime | kMag;
  s.t_ns = 1'234'567'890'123;
  s.mag_uT = Vec3(19.35, 0.5, -1);
  std::ostringstream out;
  const auto n = writeSampleCsv(out, std::vector<Sample>{s}, kTime | kMag);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n.value(), 1U);
  EXPECT_EQ(out.str(), "t,mx,my,mz\n1234.567890123,19.35,0.5,-1\n");
}

TEST(SampleCsvWriter, RawUnitsWriteIntegerCounts) {
  Sample s;
  s.present = kAccel | kMag;
  s.accel_g = Vec3(1.0, -0.5, 0.0001);
  s.mag_uT = Vec3(19.35, 42.75, -11.25);
  std::ostringstream out;
  ASSERT_TRUE(writeSampleCsv(out, std::vector<Sample>{s}, kAccel | kMag, Units::raw).ok());
  EXPECT_EQ(out.str(), "ax,ay,az,mx,my,mz\n16384,-8192,2,129,285,-75\n");
}

TEST(SampleCsvWriter, EngineeringRoundTripIsExact) {
  const std::uint8_t all = kTime | kAccel | kGyro | kMag | kTemp;
  const std::vector<Sample> in = randomSamples(500, all);
  std::ostringstream out;
  ASSERT_TRUE(writeSampleCsv(out, in, all).ok());
  const SampleLog log = readOk(out.str(), {});
  ASSERT_EQ(log.samples.size(), in.size());
  EXPECT_EQ(log.channels, all);
  for (std::size_t i = 0; i < in.size(); ++i) {
    // Shortest round-trip formatting reads back to the same double, so equality is exact.
    EXPECT_EQ(log.samples[i].t_ns, in[i].t_ns);
    EXPECT_EQ(log.samples[i].accel_g, in[i].accel_g);
    EXPECT_EQ(log.samples[i].gyro_dps, in[i].gyro_dps);
    EXPECT_EQ(log.samples[i].mag_uT, in[i].mag_uT);
    EXPECT_EQ(log.samples[i].temp_c, in[i].temp_c);
  }
}

TEST(SampleCsvWriter, RawRoundTripReproducesTheCounts) {
  const std::string counts = "ax,ay,az,gx,gy,gz,mx,my,mz\n1240,808,17168,-5,13,200,129,285,-75\n-7552,9280,12944,1,0,-1,-34,246,-398\n";
  CsvOptions o;
  o.scale.units = Units::raw;
  o.scale.gyro_range_dps = 1000;  // 32.8 LSB per deg/s: not a power of two
  const SampleLog log = readOk(counts, o);
  ASSERT_EQ(log.samples.size(), 2U);
  std::ostringstream out;
  ASSERT_TRUE(writeSampleCsv(out, log.samples, log.channels, o.scale).ok());
  EXPECT_EQ(out.str(), counts);
}

TEST(SampleCsvWriter, InvalidScaleIsAnError) {
  ScaleOptions bad;
  bad.mag_bits = 15;
  std::ostringstream out;
  const auto r = writeSampleCsv(out, std::vector<Sample>{}, kMag, bad);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, CsvError::Code::bad_options);
}

}  // namespace
}  // namespace imucal::hw
