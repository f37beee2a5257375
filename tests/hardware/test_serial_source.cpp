// Specifications of the serial path (issue 5, item 1 and the Acceptance): LineFramer on its own,
// then SerialSource end to end through a pseudo-terminal pair. The test plays the
// microcontroller: it writes to the pty master what a board prints (the real recordings of
// ../shared/data/real byte for byte, or a seeded synthetic stream) in randomly sized chunks, and
// injects faults (garbage bytes, split lines, a stall, the device vanishing and returning). The
// source reads the slave through a symlink, as /dev/serial/by-id/... links to /dev/ttyUSB0; an
// unplug closes the master and removes the link, a replug makes a new pty and a new link.
//
// Expected values are computed independently of the serial code: by SampleCsvReader over the
// same file (the reference parser of logged files), or from the synthetic stream's own record of
// what it wrote. Backoff and stall times are short (tens of ms) so the tests take seconds.
#include <gtest/gtest.h>

#include <imucal/hardware/line_framer.hpp>
#include <imucal/hardware/sample_file.hpp>
#include <imucal/hardware/serial_source.hpp>

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include "real_data.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using imucal::Channel;
using imucal::Sample;
using namespace imucal::hw;

// --- LineFramer -----------------------------------------------------------------------------

std::vector<FramedLine> frame(LineFramer& f, const std::string& bytes, std::vector<std::string>& store) {
  std::vector<FramedLine> out;
  f.push(std::span<const char>(bytes.data(), bytes.size()), [&](const FramedLine& l) {
    store.emplace_back(l.text);
    out.push_back(l);
  });
  for (std::size_t i = 0; i < out.size(); ++i) out[i].text = store[store.size() - out.size() + i];
  return out;
}

TEST(LineFramer, CrlfSplitAcrossReadsIsOneTerminator) {
  LineFramer f(64);
  std::vector<std::string> s;
  EXPECT_TRUE(frame(f, "1,2,3\r", s).size() == 1);
  EXPECT_TRUE(frame(f, "\n4,5", s).empty());
  const auto l = frame(f, ",6\n7\r8\n", s);
  ASSERT_EQ(l.size(), 3U);
  EXPECT_EQ(l[0].text, "4,5,6");
  EXPECT_EQ(l[1].text, "7");   // a lone CR ends a line too
  EXPECT_EQ(l[2].text, "8");
  EXPECT_EQ(s[0], "1,2,3");
}

TEST(LineFramer, NonTextBytesMarkTheWholeLineGarbledAndAreNeverDropped) {
  LineFramer f(64);
  std::vector<std::string> s;
  const auto l = frame(f, "12\xff" "3,4\n\0\n5,6\n", s);
  // (the literal NUL ends the string constant: only "12\xff3,4\n" is pushed)
  ASSERT_EQ(l.size(), 1U);
  EXPECT_EQ(l[0].kind, FramedKind::garbled);
  EXPECT_EQ(l[0].text, "12\xff" "3,4");
  std::string with_nul("a\0b\nok\n", 7);
  const auto m = frame(f, with_nul, s);
  ASSERT_EQ(m.size(), 2U);
  EXPECT_EQ(m[0].kind, FramedKind::garbled);
  EXPECT_EQ(m[1].kind, FramedKind::line);
  EXPECT_EQ(m[1].text, "ok");
}

TEST(LineFramer, OverlongLineIsReportedOnceAndTheNextLineIsIntact) {
  LineFramer f(16);
  std::vector<std::string> s;
  const auto l = frame(f, std::string(40, '7') + "\n1,2\n", s);
  ASSERT_EQ(l.size(), 2U);
  EXPECT_EQ(l[0].kind, FramedKind::overlong);
  EXPECT_EQ(l[0].text.size(), 16U);
  EXPECT_EQ(l[1].kind, FramedKind::line);
  EXPECT_EQ(l[1].text, "1,2");
}

TEST(LineFramer, SyncDiscardsBytesUpToTheFirstTerminatorOnly) {
  LineFramer f(64, /*sync=*/true);
  std::vector<std::string> s;
  const auto l = frame(f, "3,456,-7\r\n1,2,3\r\n", s);  // "3,456,-7": maybe the tail of "-123,456,-7"
  ASSERT_EQ(l.size(), 2U);
  EXPECT_EQ(l[0].kind, FramedKind::fragment);
  EXPECT_EQ(l[1].kind, FramedKind::line);
  EXPECT_EQ(l[1].text, "1,2,3");
  // A stream that starts at a line boundary loses nothing.
  LineFramer g(64, true);
  const auto m = frame(g, "\r\n9,8,7\n", s);
  ASSERT_EQ(m.size(), 1U);
  EXPECT_EQ(m[0].text, "9,8,7");
  // reset() reports a partial line and re-arms sync.
  frame(g, "5,5", s);
  EXPECT_TRUE(g.reset(true));
  EXPECT_FALSE(g.reset(true));
}

// --- the pseudo-terminal "microcontroller" ----------------------------------------------------

/// A pty pair whose slave is reachable at a fixed symlink; unplug() and replug() emulate a USB
/// serial adapter vanishing and returning under the same name.
class FakeDevice {
 public:
  explicit FakeDevice(fs::path link) : link_(std::move(link)) { plug(); }
  ~FakeDevice() { unplug(); }
  FakeDevice(const FakeDevice&) = delete;
  FakeDevice& operator=(const FakeDevice&) = delete;

  void plug() {
    termios raw{};
    ::cfmakeraw(&raw);
    char name[256] = {};
    ASSERT_EQ(::openpty(&master_, &slave_, name, &raw, nullptr), 0) << std::strerror(errno);
    std::error_code ec;
    fs::remove(link_, ec);
    fs::create_symlink(name, link_);
  }
  void unplug() {
    if (master_ >= 0) ::close(master_);
    if (slave_ >= 0) ::close(slave_);
    master_ = slave_ = -1;
    std::error_code ec;
    fs::remove(link_, ec);
  }
  /// Writes all bytes (blocking while the pty buffer is full).
  void write(std::string_view bytes) const {
    while (!bytes.empty()) {
      const ssize_t n = ::write(master_, bytes.data(), bytes.size());
      if (n < 0 && errno == EINTR) continue;
      ASSERT_GT(n, 0) << std::strerror(errno);
      bytes.remove_prefix(static_cast<std::size_t>(n));
    }
  }
  /// Writes in seeded random chunks of 1..max_chunk bytes: lines split across reads.
  void writeChunked(std::string_view bytes, std::mt19937_64& rng, std::size_t max_chunk = 64) const {
    std::uniform_int_distribution<std::size_t> len(1, max_chunk);
    while (!bytes.empty()) {
      const std::size_t n = std::min(bytes.size(), len(rng));
      write(bytes.substr(0, n));
      bytes.remove_prefix(n);
    }
  }
  [[nodiscard]] const fs::path& path() const { return link_; }

 private:
  fs::path link_;
  int master_ = -1;
  int slave_ = -1;
};

class SerialPty : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("imucal_serial." + std::to_string(::getpid()) + "." + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  static SerialOptions fastOptions(const fs::path& dev, std::vector<std::string> columns) {
    SerialOptions o;
    o.path = dev.string();
    o.columns = std::move(columns);
    o.reconnect_min = 10ms;
    o.reconnect_max = 40ms;
    o.stall_after = 100ms;
    return o;
  }
  /// Collects samples until `want` arrived or `limit` passed.
  static std::vector<Sample> collect(SampleSource& src, std::size_t want,
                                     std::chrono::milliseconds limit = 5000ms) {
    std::vector<Sample> got;
    const auto end = std::chrono::steady_clock::now() + limit;
    while (got.size() < want && std::chrono::steady_clock::now() < end) {
      auto r = src.next(20ms);
      EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().describe());
      if (!r.ok()) break;
      if (r.value()) got.push_back(*r.value());
    }
    return got;
  }
  /// Waits until pred(status) holds or `limit` passed, pumping next() (the source works only
  /// inside next()); samples that arrive meanwhile are appended to `sink`.
  template <class Pred>
  static bool pumpUntil(SampleSource& src, Pred pred, std::vector<Sample>& sink,
                        std::chrono::milliseconds limit = 3000ms) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      if (pred(src.status())) return true;
      auto r = src.next(5ms);
      if (r.ok() && r.value()) sink.push_back(*r.value());
    }
    return pred(src.status());
  }
  static std::string readFile(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream os;
    os << in.rdbuf();
    return os.str();
  }
  fs::path dir_;
};

/// Plays a real recording through the pty and checks that the source delivers exactly what the
/// file reader makes of the same bytes: every well-formed line as the same sample, in order,
/// and every malformed one counted.
void expectSameAsFileReader(SerialSource& src, const FakeDevice& dev, const fs::path& file,
                            const CsvOptions& reference_options, std::uint64_t seed) {
  auto ref = readSampleCsv(file, reference_options);
  ASSERT_TRUE(ref.ok()) << ref.error().describe();
  const std::vector<Sample>& want = ref.value().samples;
  std::ifstream in(file, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  const std::string bytes = os.str();

  const std::int64_t t_before = monotonicNowNs();
  std::thread writer([&] {
    std::mt19937_64 rng(seed);
    dev.write("\r\n");  // the board's first line end: the source syncs on it
    dev.writeChunked(bytes, rng);
  });
  std::vector<Sample> got;
  const auto end = std::chrono::steady_clock::now() + 10s;
  while (got.size() < want.size() && std::chrono::steady_clock::now() < end) {
    auto r = src.next(20ms);
    ASSERT_TRUE(r.ok());
    if (r.value()) got.push_back(*r.value());
  }
  writer.join();
  // Let the last lines' counters settle (a malformed last line produces no sample).
  for (int i = 0; i < 5; ++i) (void)src.next(10ms);
  const std::int64_t t_after = monotonicNowNs();

  ASSERT_EQ(got.size(), want.size());
  const DropCounts& d = ref.value().drops;
  const SourceStatus st = src.status();
  EXPECT_EQ(st.samples, want.size());
  EXPECT_EQ(st.malformed, d.malformed);
  EXPECT_EQ(st.saturated, d.saturated);
  EXPECT_EQ(st.zero, d.zero);
  EXPECT_EQ(st.preamble, d.preamble);
  EXPECT_EQ(st.garbled, 0U);
  EXPECT_EQ(st.fragments, 0U);
  const bool device_time = (ref.value().channels & static_cast<std::uint8_t>(Channel::time)) != 0;
  std::int64_t last_t = 0;
  for (std::size_t i = 0; i < want.size(); ++i) {
    ASSERT_TRUE(got[i].accel_g == want[i].accel_g && got[i].gyro_dps == want[i].gyro_dps &&
                got[i].mag_uT == want[i].mag_uT)
        << "sample " << i << " differs from the file reader's";
    ASSERT_TRUE(got[i].has(Channel::time));
    if (device_time) {
      ASSERT_EQ(got[i].t_ns, want[i].t_ns) << "sample " << i;
    } else {
      ASSERT_GE(got[i].t_ns, std::max(t_before, last_t)) << "host time stamps are monotonic";
      ASSERT_LE(got[i].t_ns, t_after);
      last_t = got[i].t_ns;
    }
  }
}

TEST_F(SerialPty, RealMagTumbleReachesTheSourceLineForLineWithTheTruncatedLastLineCounted) {
  IMUCAL_REAL_DATA_OR_SKIP(file, "mpu9250-xzhou-2020/part8_tumble_mag_2min.csv");
  FakeDevice dev(dir_ / "ttyUSB0");
  auto src = SerialSource::open(fastOptions(dev.path(), {"mx", "my", "mz"}));
  ASSERT_TRUE(src.ok()) << src.error().describe();
  CsvOptions ref;
  ref.columns = {"mx", "my", "mz"};
  ref.skip_bad = true;
  ref.scale.units = Units::raw;
  expectSameAsFileReader(*src.value(), dev, file, ref, 1);
  EXPECT_EQ(src.value()->status().malformed, 1U);  // `33,2,` (README of the recordings)
  EXPECT_EQ(src.value()->status().samples, 4683U);
}

TEST_F(SerialPty, RealPuttyLogWithHeaderAndBlankFieldIsAcceptedLikeTheFileReader) {
  IMUCAL_REAL_DATA_OR_SKIP(file, "icm20948-jsantiago-2021/Lab3_part8_tumble1.csv");
  FakeDevice dev(dir_ / "ttyUSB0");
  SerialOptions o = fastOptions(dev.path(), {"ax", "ay", "az", "_", "mx", "my", "mz"});
  auto src = SerialSource::open(o);
  ASSERT_TRUE(src.ok()) << src.error().describe();
  CsvOptions ref;
  ref.columns = o.columns;
  ref.skip_bad = true;
  ref.scale.units = Units::raw;
  expectSameAsFileReader(*src.value(), dev, file, ref, 2);
  EXPECT_EQ(src.value()->status().preamble, 1U);  // the PuTTY log line
  EXPECT_EQ(src.value()->status().saturated, 65U);
}

TEST_F(SerialPty, RealGyroLogKeepsTheDeviceTimeColumnAndCountsTheMeanLine) {
  IMUCAL_REAL_DATA_OR_SKIP(file, "mpu9250-jayala-2020/putty.csv");
  FakeDevice dev(dir_ / "ttyUSB0");
  auto src = SerialSource::open(fastOptions(dev.path(), {"gx", "gy", "gz", "t_ms"}));
  ASSERT_TRUE(src.ok()) << src.error().describe();
  CsvOptions ref;
  ref.columns = {"gx", "gy", "gz", "t_ms"};
  ref.skip_bad = true;
  ref.scale.units = Units::raw;
  expectSameAsFileReader(*src.value(), dev, file, ref, 3);
  EXPECT_EQ(src.value()->status().malformed, 1U);  // the student's mean `92.958,327.11,222.946,`
}

/// A seeded stream of raw 9-DOF lines as a board prints them; remembers what it wrote.
struct SyntheticStream {
  explicit SyntheticStream(std::uint64_t seed) : rng(seed) {}
  std::mt19937_64 rng;
  std::vector<std::array<int, 9>> lines;
  std::string next(std::size_t n) {
    std::uniform_int_distribution<int> v(-20000, 20000);
    std::string out;
    for (std::size_t i = 0; i < n; ++i) {
      std::array<int, 9> c{};
      for (int& x : c) x = v(rng);
      lines.push_back(c);
      for (std::size_t k = 0; k < 9; ++k) out += std::to_string(c[k]) + (k < 8 ? "," : "\r\n");
    }
    return out;
  }
};

void expectMatches(const std::vector<Sample>& got, const std::vector<std::array<int, 9>>& want,
                   std::size_t first_want) {
  const ScaleOptions scale = rawCounts();
  ASSERT_LE(first_want + got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    const auto& c = want[first_want + i];
    // MPU-9250 defaults: 16384 LSB/g, 131 LSB/(deg/s), 0.15 µT/LSB.
    ASSERT_NEAR(got[i].accel_g.x(), c[0] / 16384.0, 1e-12) << "sample " << i;
    ASSERT_NEAR(got[i].gyro_dps.z(), c[5] / 131.0, 1e-12) << "sample " << i;
    ASSERT_NEAR(got[i].mag_uT.z(), c[8] * 0.15, 1e-9) << "sample " << i;
  }
  (void)scale;
}

TEST_F(SerialPty, GarbageSplitLinesAndAStallAreSurvivedAndCounted) {
  FakeDevice dev(dir_ / "ttyUSB0");
  auto opened = SerialSource::open(fastOptions(dev.path(), SerialOptions{}.columns));
  ASSERT_TRUE(opened.ok()) << opened.error().describe();
  SerialSource& src = *opened.value();
  SyntheticStream gen(7);
  // What the board prints: a boot banner, 300 lines, a burst of line noise, a line with a stray
  // 0xFF inside a number, a stall, 300 more lines.
  const std::string banner = "\r\nMPU-9250 demo v1.2\r\nax,ay,az,gx,gy,gz,mx,my,mz\r\n";
  const std::string part1 = gen.next(300);
  const std::string garbage("\xff\xfe\0\x80\r\n", 6);
  const std::string corrupted = "1\xff" "23,4,5,6,7,8,9,10,11\r\n";  // never "123,...": counted
  const std::string part2 = gen.next(300);

  std::atomic<bool> stalling{false};
  std::thread writer([&] {
    std::mt19937_64 rng(11);
    dev.writeChunked(banner + part1 + garbage + corrupted, rng, 17);
    stalling = true;
    std::this_thread::sleep_for(400ms);  // > stall_after (100 ms)
    stalling = false;
    dev.writeChunked(part2, rng, 17);
  });
  std::vector<Sample> got;
  bool saw_stall = false;
  const auto end = std::chrono::steady_clock::now() + 5s;
  while (got.size() < 600 && std::chrono::steady_clock::now() < end) {
    auto r = src.next(20ms);
    ASSERT_TRUE(r.ok());
    if (r.value()) got.push_back(*r.value());
    if (src.status().state == SourceState::stalled) saw_stall = true;
  }
  writer.join();
  ASSERT_EQ(got.size(), 600U);
  expectMatches(got, gen.lines, 0);
  const SourceStatus st = src.status();
  EXPECT_TRUE(saw_stall) << "a 400 ms silence with stall_after = 100 ms is reported";
  EXPECT_EQ(st.state, SourceState::streaming);
  EXPECT_EQ(st.preamble, 2U);  // the banner and the column names
  EXPECT_EQ(st.garbled, 2U);   // the noise burst and the corrupted line
  EXPECT_EQ(st.malformed, 2U);
  EXPECT_EQ(st.samples, 600U);
}

TEST_F(SerialPty, UnplugAndReplugIsSurvivedWithNoLineLostAfterReconnection) {
  FakeDevice dev(dir_ / "ttyUSB0");
  auto opened = SerialSource::open(fastOptions(dev.path(), SerialOptions{}.columns));
  ASSERT_TRUE(opened.ok()) << opened.error().describe();
  SerialSource& src = *opened.value();
  SyntheticStream gen(5);
  std::mt19937_64 rng(3);

  // (The writes run on their own thread: a pty buffers only a few KiB until the source reads.)
  const std::string first = "\r\n" + gen.next(200);
  std::thread w1([&] { dev.writeChunked(first, rng); });
  std::vector<Sample> got = collect(src, 200);
  w1.join();
  ASSERT_EQ(got.size(), 200U);
  dev.write("12,34,5");  // a line cut by the unplug
  std::vector<Sample> during;
  ASSERT_TRUE(pumpUntil(src, [](const SourceStatus& s) { return s.bytes > 0 && s.lines >= 200; }, during));
  std::this_thread::sleep_for(20ms);
  (void)src.next(20ms);

  dev.unplug();
  ASSERT_TRUE(pumpUntil(src, [](const SourceStatus& s) { return s.state == SourceState::disconnected; }, during));
  SourceStatus st = src.status();
  EXPECT_NE(st.detail.find("gone"), std::string::npos) << st.detail;
  EXPECT_NE(st.detail.find("next try in"), std::string::npos) << st.detail;
  // While it is gone the source keeps retrying and keeps saying so, without blocking next().
  const auto t0 = std::chrono::steady_clock::now();
  auto r = src.next(50ms);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r.value().has_value());
  EXPECT_EQ(src.status().state, SourceState::disconnected);

  dev.plug();
  ASSERT_TRUE(pumpUntil(src, [](const SourceStatus& s) { return s.connects == 2; }, during));
  EXPECT_TRUE(during.empty());
  // The board boots again: a line end, then data.
  const std::size_t first_after = gen.lines.size();
  const std::string second = "\r\n" + gen.next(300);
  std::thread w2([&] { dev.writeChunked(second, rng); });
  std::vector<Sample> after = collect(src, 300);
  w2.join();
  ASSERT_EQ(after.size(), 300U) << "every well-formed line after the reconnection arrives";
  expectMatches(after, gen.lines, first_after);
  st = src.status();
  EXPECT_EQ(st.disconnects, 1U);
  EXPECT_EQ(st.connects, 2U);
  EXPECT_EQ(st.fragments, 1U);  // "12,34,5" was discarded, not parsed
  EXPECT_EQ(st.malformed, 0U);
  EXPECT_EQ(st.state, SourceState::streaming);
}

TEST_F(SerialPty, WithoutSyncTheFirstLineAfterAConnectIsKept) {
  FakeDevice dev(dir_ / "ttyUSB0");
  SerialOptions o = fastOptions(dev.path(), SerialOptions{}.columns);
  o.sync_on_connect = false;
  auto src = SerialSource::open(o);
  ASSERT_TRUE(src.ok());
  SyntheticStream gen(9);
  dev.write(gen.next(10));
  std::vector<Sample> got = collect(*src.value(), 10);
  ASSERT_EQ(got.size(), 10U);
  expectMatches(got, gen.lines, 0);
}

TEST_F(SerialPty, LinesOfOneBatchGetDistinctHostStampsWithinTheBatch) {
  // Ten lines written at once reach one read: their host stamps must increase strictly (a gyro
  // integrator would see dt = 0 otherwise) and lie between the write and the last delivery.
  FakeDevice dev(dir_ / "ttyUSB0");
  SerialOptions o = fastOptions(dev.path(), SerialOptions{}.columns);
  o.sync_on_connect = false;
  o.batch = 20ms;
  auto src = SerialSource::open(o);
  ASSERT_TRUE(src.ok());
  SyntheticStream gen(3);
  const std::int64_t before = monotonicNowNs();
  dev.write(gen.next(10));
  std::vector<Sample> got = collect(*src.value(), 10);
  const std::int64_t after = monotonicNowNs();
  ASSERT_EQ(got.size(), 10U);
  expectMatches(got, gen.lines, 0);
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_GE(got[i].t_ns, before) << i;
    EXPECT_LE(got[i].t_ns, after) << i;
    if (i > 0) {
      EXPECT_GT(got[i].t_ns, got[i - 1].t_ns) << i;
    }
  }
  // The batch waited about 20 ms after the first bytes: the stamps span part of that wait.
  EXPECT_GE(after - before, 20'000'000);
}

TEST_F(SerialPty, StopFromAnotherThreadEndsAWaitingNextPromptly) {
  FakeDevice dev(dir_ / "ttyUSB0");
  auto opened = SerialSource::open(fastOptions(dev.path(), SerialOptions{}.columns));
  ASSERT_TRUE(opened.ok());
  SerialSource& src = *opened.value();
  std::chrono::steady_clock::duration waited{};
  std::thread t([&] {
    const auto t0 = std::chrono::steady_clock::now();
    auto r = src.next(10s);
    waited = std::chrono::steady_clock::now() - t0;
    EXPECT_TRUE(r.ok());
    EXPECT_FALSE(r.ok() && r.value().has_value());
  });
  std::this_thread::sleep_for(50ms);
  src.stop();
  t.join();
  EXPECT_LT(waited, 1s);
  EXPECT_EQ(src.status().state, SourceState::stopped);
  // Also while the device is gone (the source is waiting for a retry).
  FakeDevice dev2(dir_ / "ttyUSB1");
  SerialOptions o = fastOptions(dev2.path(), SerialOptions{}.columns);
  o.reconnect_min = 5000ms;
  o.reconnect_max = 5000ms;
  auto second = SerialSource::open(o);
  ASSERT_TRUE(second.ok());
  dev2.unplug();
  std::vector<Sample> sink;
  ASSERT_TRUE(pumpUntil(*second.value(), [](const SourceStatus& s) { return s.state == SourceState::disconnected; }, sink));
  std::thread t2([&] {
    const auto t0 = std::chrono::steady_clock::now();
    (void)second.value()->next(10s);
    waited = std::chrono::steady_clock::now() - t0;
  });
  std::this_thread::sleep_for(50ms);
  second.value()->stop();
  t2.join();
  EXPECT_LT(waited, 1s);
}

TEST_F(SerialPty, AMissingDeviceIsAClearErrorUnlessAskedToWait) {
  const fs::path missing = dir_ / "ttyACM7";
  SerialOptions o = fastOptions(missing, SerialOptions{}.columns);
  auto r = SerialSource::open(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, SourceError::Code::open_failed);
  EXPECT_NE(r.error().describe().find("ttyACM7"), std::string::npos) << r.error().describe();

  o.wait_for_device = true;
  auto w = SerialSource::open(o);
  ASSERT_TRUE(w.ok());
  EXPECT_EQ(w.value()->status().state, SourceState::connecting);
  FakeDevice dev(missing);  // plugged in later
  std::vector<Sample> sink;
  EXPECT_TRUE(pumpUntil(*w.value(), [](const SourceStatus& s) { return s.connects == 1; }, sink));
}

TEST_F(SerialPty, ARegularFileIsNotATerminal) {
  const fs::path f = dir_ / "not_a_tty";
  std::ofstream(f) << "1,2,3\n";
  auto r = SerialSource::open(fastOptions(f, {"ax", "ay", "az"}));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("not a terminal"), std::string::npos) << r.error().message;
}

TEST(SerialOptions, ValidateNamesTheProblem) {
  SerialOptions o;
  o.path = "/dev/ttyUSB0";
  EXPECT_FALSE(o.validate());
  o.baud = 12345;
  EXPECT_NE(o.validate().value_or("").find("baud"), std::string::npos);
  o.baud = 115200;
  o.reconnect_max = 1ms;
  EXPECT_NE(o.validate().value_or("").find("backoff"), std::string::npos);
}

}  // namespace
