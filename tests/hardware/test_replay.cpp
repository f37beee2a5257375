// Specifications of ReplaySource (issue 5, item 4): a sample file read back as a source.
#include <gtest/gtest.h>

#include <imucal/hardware/replay_source.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "csv_test_support.hpp"

namespace {

using namespace std::chrono_literals;
using imucal::Channel;
using imucal::Sample;
using namespace imucal::hw;
using imucal::hw::test::writeTempFile;

std::string tenSamplesAt100Hz() {
  std::ostringstream os;
  os << "t,ax,ay,az\n";
  for (int k = 0; k < 10; ++k) os << k * 0.01 << "," << 0.1 * k << ",0,1\n";
  return os.str();
}

TEST(ReplaySource, DeliversEveryValidSampleInOrderThenEnds) {
  ReplayOptions o;
  o.path = writeTempFile(tenSamplesAt100Hz());
  auto src = ReplaySource::open(o);
  ASSERT_TRUE(src.ok()) << src.error().describe();
  for (int k = 0; k < 10; ++k) {
    auto r = src.value()->next(10ms);
    ASSERT_TRUE(r.ok() && r.value().has_value()) << "sample " << k;
    EXPECT_EQ(r.value()->t_ns, k * 10'000'000LL);
    EXPECT_NEAR(r.value()->accel_g.x(), 0.1 * k, 1e-12);
  }
  auto end = src.value()->next(10ms);
  ASSERT_TRUE(end.ok());
  EXPECT_FALSE(end.value().has_value());
  EXPECT_EQ(src.value()->status().state, SourceState::ended);
  EXPECT_EQ(src.value()->status().samples, 10U);
}

TEST(ReplaySource, AMalformedLineIsAnErrorWithFileAndLineUnlessSkipped) {
  const auto path = writeTempFile("ax,ay,az\n0,0,1\n0,x,1\n0,0,1\n");
  ReplayOptions o;
  o.path = path;
  auto src = ReplaySource::open(o);
  ASSERT_TRUE(src.ok());
  ASSERT_TRUE(src.value()->next(10ms).ok());
  auto bad = src.value()->next(10ms);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, SourceError::Code::malformed);
  EXPECT_NE(bad.error().describe().find(path.string() + ":3"), std::string::npos) << bad.error().describe();

  o.csv.skip_bad = true;
  auto skipping = ReplaySource::open(o);
  ASSERT_TRUE(skipping.ok());
  int n = 0;
  for (;;) {
    auto r = skipping.value()->next(10ms);
    ASSERT_TRUE(r.ok());
    if (!r.value()) break;
    ++n;
  }
  EXPECT_EQ(n, 2);
  EXPECT_EQ(skipping.value()->status().malformed, 1U);
}

TEST(ReplaySource, RealtimePacesByTheTimeColumn) {
  ReplayOptions o;
  o.path = writeTempFile(tenSamplesAt100Hz());
  o.realtime = true;
  auto src = ReplaySource::open(o);
  ASSERT_TRUE(src.ok());
  const auto t0 = std::chrono::steady_clock::now();
  int n = 0;
  while (n < 10) {
    auto r = src.value()->next(100ms);
    ASSERT_TRUE(r.ok());
    if (r.value()) ++n;
  }
  const auto took = std::chrono::steady_clock::now() - t0;
  // Samples 0..9 at 10 ms steps: the last is due 90 ms after the first (scheduling adds a little).
  EXPECT_GE(took, 90ms);
  EXPECT_LT(took, 1000ms);
}

TEST(ReplaySource, RealtimeWithoutATimeColumnIsRefused) {
  ReplayOptions o;
  o.path = writeTempFile("ax,ay,az\n0,0,1\n");
  o.realtime = true;
  auto src = ReplaySource::open(o);
  ASSERT_FALSE(src.ok());
  EXPECT_EQ(src.error().code, SourceError::Code::bad_spec);
}

TEST(ReplaySource, StopEndsARealtimeWaitPromptly) {
  std::ostringstream os;
  os << "t,ax,ay,az\n0,0,0,1\n100,0,0,1\n";  // the second sample is due after 100 s
  ReplayOptions o;
  o.path = writeTempFile(os.str());
  o.realtime = true;
  auto src = ReplaySource::open(o);
  ASSERT_TRUE(src.ok());
  ASSERT_TRUE(src.value()->next(10ms).value().has_value());
  std::thread stopper([&] {
    std::this_thread::sleep_for(50ms);
    src.value()->stop();
  });
  const auto t0 = std::chrono::steady_clock::now();
  auto r = src.value()->next(10s);
  stopper.join();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r.value().has_value());
  EXPECT_EQ(src.value()->status().state, SourceState::stopped);
}

TEST(ReplaySource, AMissingFileIsAnOpenError) {
  ReplayOptions o;
  o.path = "/nonexistent/imucal/replay.csv";
  auto src = ReplaySource::open(o);
  ASSERT_FALSE(src.ok());
  EXPECT_EQ(src.error().code, SourceError::Code::open_failed);
  EXPECT_NE(src.error().describe().find("replay.csv"), std::string::npos);
}

}  // namespace
