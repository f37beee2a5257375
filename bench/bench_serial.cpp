// The cost of the serial path (issue 5 Acceptance: at most 1 % of a core at 1 kHz): SerialSource
// reading 9-DOF raw lines from a pseudo-terminal, framed, parsed and converted, measured as CPU
// time of the consuming thread per sample.
//   BM_SerialLinePaced1kHz/B: a writer thread prints one line every 1 ms, as a board at 1 kHz
//     does; the source batches for B µs after the first bytes (SerialOptions::batch; 0 = one
//     poll wake-up and read per line, 10000 = the default). CPU time per iteration × 1000 /s is
//     the fraction of a core at 1 kHz.
//   BM_SerialLineBurst: lines written as fast as the pty takes them (many lines per read): the
//     framing and parsing cost alone.
//   BM_ParseLine: SampleLineParser::parse of one line, for comparison.
#include <benchmark/benchmark.h>

#include <imucal/hardware/serial_source.hpp>

#include <atomic>
#include <filesystem>
#include <string>
#include <thread>

#include <cerrno>

#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

namespace {

using namespace std::chrono_literals;
using namespace imucal::hw;

const std::string kLine = "-1234,567,16001,12,-40,3,211,-130,-402\r\n";

struct Pty {
  int master = -1, slave = -1;
  std::string name;
  Pty() {
    termios raw{};
    ::cfmakeraw(&raw);
    char n[256] = {};
    if (::openpty(&master, &slave, n, &raw, nullptr) == 0) name = n;
  }
  ~Pty() {
    ::close(master);
    ::close(slave);
  }
};

void run(benchmark::State& state, bool paced, std::chrono::microseconds batch) {
  Pty pty;
  SerialOptions o;
  o.path = pty.name;
  o.sync_on_connect = false;
  o.batch = batch;
  auto src = SerialSource::open(o);
  if (!src) {
    state.SkipWithError(src.error().describe().c_str());
    return;
  }
  if (!paced) ::fcntl(pty.master, F_SETFL, ::fcntl(pty.master, F_GETFL) | O_NONBLOCK);
  std::atomic<bool> done{false};
  std::thread writer([&] {
    auto due = std::chrono::steady_clock::now();
    std::string burst;
    for (int i = 0; i < 64; ++i) burst += kLine;
    std::size_t off = 0;
    while (!done.load()) {
      if (paced) {
        due += 1ms;
        std::this_thread::sleep_until(due);
        if (::write(pty.master, kLine.data(), kLine.size()) < 0) break;
      } else {
        const ssize_t w = ::write(pty.master, burst.data() + off, burst.size() - off);
        if (w < 0 && errno != EAGAIN) break;
        if (w < 0) {
          std::this_thread::sleep_for(50us);  // the pty is full: the reader is behind
        } else {
          off = (off + static_cast<std::size_t>(w)) % burst.size();  // never cut a line
        }
      }
    }
  });
  std::size_t n = 0;
  for (auto _ : state) {
    for (;;) {
      auto r = src.value()->next(100ms);
      if (!r.ok()) break;
      if (r.value()) {
        benchmark::DoNotOptimize(r.value()->accel_g);
        ++n;
        break;
      }
    }
  }
  done = true;
  src.value()->stop();
  // Drain so that the writer never blocks on a full pty.
  ::close(pty.slave);
  pty.slave = -1;
  writer.join();
  state.counters["samples"] = static_cast<double>(n);
  state.counters["malformed"] = static_cast<double>(src.value()->status().malformed);
}

void BM_SerialLinePaced1kHz(benchmark::State& state) {
  run(state, true, std::chrono::microseconds(state.range(0)));
}
void BM_SerialLineBurst(benchmark::State& state) { run(state, false, SerialOptions{}.batch); }

void BM_ParseLine(benchmark::State& state) {
  auto p = SampleLineParser::fromColumns(SerialOptions{}.columns, rawCounts());
  for (auto _ : state) {
    auto r = p.value().parse(std::string_view(kLine).substr(0, kLine.size() - 2));
    benchmark::DoNotOptimize(r.sample);
  }
}

}  // namespace

BENCHMARK(BM_SerialLinePaced1kHz)->Arg(0)->Arg(4000)->Arg(10000)->Iterations(3000);
BENCHMARK(BM_SerialLineBurst);
BENCHMARK(BM_ParseLine);
BENCHMARK_MAIN();
