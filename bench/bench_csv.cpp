// Reading speed of the sample CSV reader on a 1-million-row file of ax..mz (9 numbers a row).
// Acceptance (issue 2): 5 million numbers per second or more. items_per_second is numbers/s.
#include <benchmark/benchmark.h>

#include <imucal/hardware/sample_csv.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

namespace {

using imucal::hw::CsvOptions;
using imucal::hw::SampleCsvReader;
using imucal::hw::Units;

constexpr int kRows = 1'000'000;
constexpr int kNumbersPerRow = 9;

/// Writes (once per process) a 1M-row file as a logger would print it: engineering values with
/// 6 decimals, or integer counts. Seeded, so every run reads the same bytes.
std::filesystem::path makeFile(Units units) {
  const std::filesystem::path path = std::filesystem::temp_directory_path() /
                                     (units == Units::raw ? "imucal_bench_1M_raw.csv" : "imucal_bench_1M_eng.csv");
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> n(0.0, 1.0);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << "ax,ay,az,gx,gy,gz,mx,my,mz\n";
  char line[256];
  for (int i = 0; i < kRows; ++i) {
    if (units == Units::raw) {
      const auto c = [&](double sigma) { return static_cast<long>(n(rng) * sigma); };
      std::snprintf(line, sizeof line, "%ld,%ld,%ld,%ld,%ld,%ld,%ld,%ld,%ld\n", c(5000), c(5000), c(5000),
                    c(300), c(300), c(300), c(200), c(200), c(200));
    } else {
      std::snprintf(line, sizeof line, "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n", 0.3 * n(rng),
                    0.3 * n(rng), 0.3 * n(rng), 20 * n(rng), 20 * n(rng), 20 * n(rng), 30 * n(rng),
                    30 * n(rng), 30 * n(rng));
    }
    out << line;
  }
  return path;
}

const std::filesystem::path& fileFor(Units units) {
  static const std::filesystem::path eng = makeFile(Units::engineering);
  static const std::filesystem::path raw = makeFile(Units::raw);
  return units == Units::raw ? raw : eng;
}

void streamFile(benchmark::State& state, Units units) {
  const std::filesystem::path& path = fileFor(units);
  CsvOptions options;
  options.scale.units = units;
  std::size_t samples = 0;
  for (auto _ : state) {
    auto opened = SampleCsvReader::open(path, options);
    if (!opened.ok()) {
      state.SkipWithError(opened.error().describe().c_str());
      return;
    }
    SampleCsvReader reader = std::move(opened).value();
    samples = 0;
    double sum = 0.0;
    for (;;) {
      auto s = reader.next();
      if (!s.ok()) {
        state.SkipWithError(s.error().describe().c_str());
        return;
      }
      if (!s.value()) break;
      sum += s.value()->mag_uT.x();
      ++samples;
    }
    benchmark::DoNotOptimize(sum);
  }
  state.counters["rows"] = static_cast<double>(samples);
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(kRows) * kNumbersPerRow);
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(std::filesystem::file_size(path)));
}

void BM_StreamCsvEngineering(benchmark::State& state) { streamFile(state, Units::engineering); }
void BM_StreamCsvRaw(benchmark::State& state) { streamFile(state, Units::raw); }

void BM_ReadSampleCsvRaw(benchmark::State& state) {
  const std::filesystem::path& path = fileFor(Units::raw);
  CsvOptions options;
  options.scale.units = Units::raw;
  for (auto _ : state) {
    auto log = imucal::hw::readSampleCsv(path, options);
    if (!log.ok()) {
      state.SkipWithError(log.error().describe().c_str());
      return;
    }
    benchmark::DoNotOptimize(log.value().samples.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(kRows) * kNumbersPerRow);
}

BENCHMARK(BM_StreamCsvEngineering)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StreamCsvRaw)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadSampleCsvRaw)->Unit(benchmark::kMillisecond);

}  // namespace
