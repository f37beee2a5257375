// End-to-end specifications of `imucal record` (issue 5, item 4): it runs the built executable as
// a child process (its exit code, stderr, the file it writes, its peak memory from wait4) in a
// folder of its own per test and process.
#include <gtest/gtest.h>

#include <imucal/hardware/sample_csv.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <pty.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include "cli_harness.hpp"
#include "real_data.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using imucal::test::Child;
using imucal::test::Finished;
using imucal::test::readFile;
using imucal::test::signalChild;
using imucal::test::waitChild;

/// A pseudo-terminal in raw mode for a serial source: the child opens `name`, the test writes
/// to `master`.
struct Pty {
  int master = -1;
  int slave = -1;
  char name[256] = {};
  bool ok = false;
  Pty() {
    termios raw{};
    ::cfmakeraw(&raw);
    ok = ::openpty(&master, &slave, name, &raw, nullptr) == 0;
  }
  ~Pty() {
    if (master >= 0) ::close(master);
    if (slave >= 0) ::close(slave);
  }
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;
};

class Record : public imucal::test::CliTest {
 protected:
  Record() { capture_stdout_ = false; }

  static imucal::hw::SampleLog read(const fs::path& p) {
    auto log = imucal::hw::readSampleCsv(p, {});
    EXPECT_TRUE(log.ok()) << (log.ok() ? "" : log.error().describe());
    return log.ok() ? log.value() : imucal::hw::SampleLog{};
  }
};

TEST_F(Record, SimulatorRecordingReplaysToTheSameSamples) {
  const fs::path a = file("sim.csv");
  const fs::path b = file("back.csv");
  Finished r1 = run({"record", "--source", "sim?realtime=0&rate=100&seed=3", "--out", a, "--duration", "2"});
  ASSERT_EQ(r1.exit_code, 0) << r1.err;
  EXPECT_NE(r1.err.find("recorded 200 samples"), std::string::npos) << r1.err;
  Finished r2 = run({"record", "--source", "replay:" + a.string(), "--out", b});
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  const auto la = read(a);
  const auto lb = read(b);
  ASSERT_EQ(la.samples.size(), 200U);  // t = 0 .. 1.99 s: --duration is the sample time span
  ASSERT_EQ(lb.samples.size(), la.samples.size());
  for (std::size_t i = 0; i < la.samples.size(); ++i) {
    ASSERT_EQ(la.samples[i].t_ns, lb.samples[i].t_ns);
    ASSERT_TRUE(la.samples[i].accel_g == lb.samples[i].accel_g && la.samples[i].mag_uT == lb.samples[i].mag_uT &&
                la.samples[i].gyro_dps == lb.samples[i].gyro_dps && la.samples[i].temp_c == lb.samples[i].temp_c)
        << "sample " << i << " changed in the round trip";
  }
  EXPECT_EQ(la.samples[1].t_ns - la.samples[0].t_ns, 10'000'000);
  const std::string text = readFile(a);
  // No '#' line (other tools read the header as the first line); the sidecar names the source
  // and the units (issue 20, item 9).
  EXPECT_EQ(text.rfind("t,ax,ay,az,", 0), 0U) << text.substr(0, 200);
  EXPECT_EQ(text.find('#'), std::string::npos);
  const std::string meta = readFile(a.string() + ".meta.json");
  EXPECT_NE(meta.find("\"imucal record --source sim?realtime=0&rate=100&seed=3\""), std::string::npos) << meta;
  EXPECT_NE(meta.find("\"deg/s\""), std::string::npos) << meta;
  EXPECT_NE(meta.find("\"uT\""), std::string::npos) << meta;
}

TEST_F(Record, AnHourAt100HzStreamsInConstantMemory) {
  // Peak memory of a 1-minute and a 1-hour recording (6 000 and 360 000 samples, ~64 MB of CSV)
  // and of replaying the hour: holding the samples would cost > 50 MB; streaming costs nothing.
  const fs::path hour = file("hour.csv");
  Finished small = run({"record", "--source", "sim?realtime=0&rate=100", "--out", file("min.csv"), "--duration", "60"});
  Finished big = run({"record", "--source", "sim?realtime=0&rate=100", "--out", hour, "--duration", "3600"});
  ASSERT_EQ(small.exit_code, 0) << small.err;
  ASSERT_EQ(big.exit_code, 0) << big.err;
  EXPECT_NE(big.err.find("recorded 360000 samples"), std::string::npos) << big.err;
  EXPECT_GT(fs::file_size(hour), 50'000'000U);
  EXPECT_LT(big.max_rss_kb - small.max_rss_kb, 2048) << "1 min: " << small.max_rss_kb << " KiB, 1 h: " << big.max_rss_kb << " KiB";
  Finished replay = run({"record", "--source", "replay:" + hour.string(), "--out", "/dev/null"});
  ASSERT_EQ(replay.exit_code, 0) << replay.err;
  EXPECT_NE(replay.err.find("recorded 360000 samples"), std::string::npos) << replay.err;
  EXPECT_LT(replay.max_rss_kb - small.max_rss_kb, 4096) << "replay of 1 h: " << replay.max_rss_kb << " KiB";
}

TEST_F(Record, AKilledRecordingLosesAtMostASecond) {
  const fs::path out = file("live.csv");
  const auto t0 = std::chrono::steady_clock::now();
  Child c = start({"record", "--source", "sim?rate=100", "--out", out});  // paced in real time
  ASSERT_GT(c.pid, 0);  // never kill(-1): that signals every process of the user
  std::this_thread::sleep_for(1600ms);
  const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  signalChild(c.pid, SIGKILL);  // a crash: no chance to flush
  Finished f = waitChild(c);
  EXPECT_EQ(f.signal, SIGKILL);
  EXPECT_FALSE(fs::exists(out));  // a recording that did not end as asked stays in .partial
  imucal::hw::CsvOptions o;
  o.skip_bad = true;  // the last line may be cut in the middle
  auto log = imucal::hw::readSampleCsv(out.string() + ".partial", o);
  ASSERT_TRUE(log.ok()) << log.error().describe();
  ASSERT_FALSE(log.value().samples.empty());
  const double last_t = static_cast<double>(log.value().samples.back().t_ns) * 1e-9;
  // The first sample is at t = 0 no earlier than the spawn, so the samples generated before the
  // kill span at most elapsed_s; what is on disk must reach within 1 s of that.
  EXPECT_GT(last_t, elapsed_s - 1.0) << "on disk up to t = " << last_t << " s after " << elapsed_s << " s";
}

TEST_F(Record, AnErrorLeavesAnExistingFileAsItWasAndKeepsTheSamplesSoFar) {
  const fs::path out = file("take.csv");
  ASSERT_EQ(run({"record", "--source", "sim", "--samples", "100", "--out", out}).exit_code, 0);
  const std::string good = readFile(out);
  std::string bad = "t,ax,ay,az\n";
  for (int i = 1; i <= 50; ++i) bad += std::to_string(0.01 * i) + ",0,0,1\n";
  imucal::test::writeFile(file("bad.csv"), bad + "0.51,zero,0,1\n");
  const Finished f = run({"record", "--source", "replay:" + file("bad.csv").string(), "--out", out});
  EXPECT_EQ(f.exit_code, 1) << f.err;
  EXPECT_NE(f.err.find("bad.csv:52"), std::string::npos) << f.err;
  EXPECT_NE(f.err.find("cut short"), std::string::npos) << f.err;
  EXPECT_EQ(readFile(out), good);  // before, replaced by the 50 samples before the error
  EXPECT_EQ(read(out.string() + ".partial").samples.size(), 50U);
  // The next recording does not overwrite those samples.
  const Finished again = run({"record", "--source", "sim", "--samples", "10", "--out", out});
  EXPECT_EQ(again.exit_code, 1) << again.err;
  EXPECT_NE(again.err.find(".partial exists"), std::string::npos) << again.err;
  EXPECT_EQ(read(out.string() + ".partial").samples.size(), 50U);
  EXPECT_EQ(readFile(out), good);
}

TEST_F(Record, InterruptStopsCleanlyWithTheFileComplete) {
  const fs::path out = file("int.csv");
  Child c = start({"record", "--source", "sim?rate=100", "--out", out});
  ASSERT_GT(c.pid, 0);  // never kill(-1): that signals every process of the user
  std::this_thread::sleep_for(500ms);
  signalChild(c.pid, SIGINT);
  Finished f = waitChild(c);
  EXPECT_EQ(f.exit_code, 0) << f.err;
  EXPECT_NE(f.err.find("stopped by a signal"), std::string::npos) << f.err;
  const auto log = read(out);  // no cut line: every line is complete
  EXPECT_GT(log.samples.size(), 10U);
  EXPECT_EQ(log.drops.malformed, 0U);
}

TEST_F(Record, SerialLinesThroughAPseudoTerminalAreRecorded) {
  const Pty pty;
  ASSERT_TRUE(pty.ok);
  const fs::path out = file("serial.csv");
  Child c = start({"record", "--source", std::string("serial:") + pty.name + "?columns=ax,ay,az&units=raw",
                   "--out", out, "--samples", "100", "--quiet"});
  std::string lines = "\r\nBoard v1\r\n";
  for (int k = 0; k < 120; ++k) lines += std::to_string(k * 100) + ",0,16384\r\n";
  std::this_thread::sleep_for(300ms);  // let the child open the port (sync skips the first bytes)
  ASSERT_EQ(::write(pty.master, lines.data(), lines.size()), static_cast<ssize_t>(lines.size()));
  Finished f = waitChild(c);
  ASSERT_EQ(f.exit_code, 0) << f.err;
  const auto log = read(out);
  ASSERT_EQ(log.samples.size(), 100U);
  for (int k = 0; k < 100; ++k) {
    ASSERT_NEAR(log.samples[static_cast<std::size_t>(k)].accel_g.x(), k * 100 / 16384.0, 1e-15);
  }
  EXPECT_NE(f.err.find("1 preamble"), std::string::npos) << f.err;  // "Board v1"
}

TEST_F(Record, DurationEndsARecordingWhoseSourceGoesQuiet) {
  // 20 stamped lines, then nothing: --duration 1 counts host time while the source is quiet (it
  // waited for a sample with a later stamp for ever).
  const Pty pty;
  ASSERT_TRUE(pty.ok);
  const fs::path out = file("quiet.csv");
  Child c = start({"record", "--source", std::string("serial:") + pty.name + "?columns=t,ax,ay,az",
                   "--out", out, "--duration", "1", "--quiet"});
  ASSERT_GT(c.pid, 0);
  std::string lines = "\n";
  for (int k = 0; k < 20; ++k) lines += std::to_string(0.01 * k) + ",0,0,1\n";
  std::this_thread::sleep_for(300ms);  // let the child open the port
  ASSERT_EQ(::write(pty.master, lines.data(), lines.size()), static_cast<ssize_t>(lines.size()));
  // Not a timing test: a bound far above the 1 s asked, so that a hang fails instead of blocking.
  const auto give_up = std::chrono::steady_clock::now() + 30s;
  siginfo_t info{};
  while (std::chrono::steady_clock::now() < give_up) {
    info.si_pid = 0;
    if (::waitid(P_PID, static_cast<id_t>(c.pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == c.pid) break;
    std::this_thread::sleep_for(50ms);
  }
  if (info.si_pid != c.pid) {
    ADD_FAILURE() << "record --duration 1 still running after 30 s of a quiet source";
    signalChild(c.pid, SIGKILL);  // not reaped yet: the pid is still this child's
  }
  Finished f = waitChild(c);
  ASSERT_EQ(f.exit_code, 0) << f.err;
  EXPECT_GE(read(out).samples.size(), 19U);  // the first line may be cut by the port's start
}

TEST_F(Record, ARealRecordingReplaysWithItsMalformedLineCounted) {
  IMUCAL_REAL_DATA_OR_SKIP(path, "mpu9250-xzhou-2020/part8_tumble_mag_2min.csv");
  Finished f = run({"record", "--source", "replay:" + path.string() + "?columns=mx,my,mz&units=raw&skip_bad=1",
                    "--out", file("mag.csv")});
  ASSERT_EQ(f.exit_code, 0) << f.err;
  EXPECT_NE(f.err.find("recorded 4683 samples"), std::string::npos) << f.err;
  EXPECT_NE(f.err.find("1 malformed"), std::string::npos) << f.err;
  // Without skip_bad the truncated last line stops the recording with its file and line.
  Finished strict = run({"record", "--source", "replay:" + path.string() + "?columns=mx,my,mz&units=raw",
                         "--out", file("mag2.csv")});
  EXPECT_EQ(strict.exit_code, 1);
  EXPECT_NE(strict.err.find("part8_tumble_mag_2min.csv:4684"), std::string::npos) << strict.err;
}

TEST_F(Record, BadSourcesAreUsageErrorsAndMissingFilesFailures) {
  Finished kind = run({"record", "--source", "usb:/dev/x", "--out", file("x.csv")});
  EXPECT_EQ(kind.exit_code, 2);
  EXPECT_NE(kind.err.find("unknown source 'usb'"), std::string::npos) << kind.err;
  Finished opt = run({"record", "--source", "serial:/dev/ttyUSB0?baud=fast", "--out", file("x.csv")});
  EXPECT_EQ(opt.exit_code, 2);
  EXPECT_NE(opt.err.find("baud"), std::string::npos) << opt.err;
  Finished missing = run({"record", "--source", "replay:" + file("none.csv").string(), "--out", file("x.csv")});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("none.csv"), std::string::npos) << missing.err;
  Finished mpu = run({"record", "--source", "mpu9250:/dev/i2c-1?addr=0x42", "--out", file("x.csv")});
  EXPECT_EQ(mpu.exit_code, 2);
  EXPECT_NE(mpu.err.find("addr"), std::string::npos) << mpu.err;
}

}  // namespace
