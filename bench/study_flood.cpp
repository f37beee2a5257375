// study_flood: a hostile peer on the raw topics, for the reader's bound on keys (docs/dds.md, "A
// reader's bound on keys"; scripts/flood_study.sh runs it against `imucal run --source dds` and
// prints the service's resident memory as it goes).
//
//   study_flood --domain D [--mode ids|batch-one|batch-new|batch-turn] [--seconds 15]
//               [--groups 4000]
//
//   ids         imucal/raw, a new sensor id for every sample ("h0", "h1", ...)
//   batch-one   imucal/raw_batch, one group, every batch 256 entries of sensor ids f0..f4999 in turn
//   batch-new   imucal/raw_batch, a new group for every batch
//   batch-turn  imucal/raw_batch, --groups groups in turn
//
// It writes as fast as dds_write lets it (RELIABLE, KEEP_LAST; a write that Cyclone's flow control
// holds back beyond the reliability's max_blocking_time fails and is counted, and the flood goes
// on), after waiting up to 10 s for a reader, and prints how many samples it wrote. Loopback only (the
// transport's embedded configuration unless CYCLONEDDS_URI says otherwise).
#include <imucal/transport/transport.hpp>

#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <string>

int main(int argc, char** argv) {
  namespace tp = imucal::transport;
  CLI::App app("A hostile peer writing samples under new keys on imucal/raw or imucal/raw_batch");
  unsigned domain = 0;
  std::string mode = "ids";
  double seconds = 15.0;
  unsigned groups = 4000;
  app.add_option("--domain", domain, "DDS domain id")->required()->check(CLI::Range(0U, tp::kMaxDomainId));
  app.add_option("--mode", mode, "ids, batch-one, batch-new or batch-turn")
      ->check(CLI::IsMember({"ids", "batch-one", "batch-new", "batch-turn"}));
  app.add_option("--seconds", seconds, "How long to write [s]")->check(CLI::Range(0.1, 3600.0));
  app.add_option("--groups", groups, "Groups written in turn by batch-turn")->check(CLI::Range(1U, 1U << 20U));
  CLI11_PARSE(app, argc, argv);

  using Clock = std::chrono::steady_clock;
  try {
    tp::Participant p(domain);
    imucal::Sample s;
    s.present = static_cast<std::uint8_t>(imucal::Channel::time) | static_cast<std::uint8_t>(imucal::Channel::accel);
    s.accel_g = imucal::Vec3(0.0, 0.0, 1.0);
    long long written = 0;
    long long refused = 0;  // writes that timed out (flow control)
    const auto attempt = [&](auto& w, const auto& m, long long n) {
      try {
        w.write(m);
        written += n;
      } catch (const tp::Error&) {
        ++refused;
      }
    };
    Clock::time_point stop;
    const auto begin = [&](const auto& w) {  // the flood's time runs from a reader's arrival
      if (!w.waitForReaders(1, std::chrono::seconds(10))) std::fprintf(stderr, "study_flood: no reader within 10 s\n");
      stop = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    };
    if (mode == "ids") {
      tp::RawWriter w(p);
      begin(w);
      for (long long k = 0; (k & 1023) != 0 || Clock::now() < stop; ++k) {  // the clock every 1024th
        s.t_ns = (k + 1) * 1'000'000;
        attempt(w, tp::RawMessage{"h" + std::to_string(k), s}, 1);
      }
    } else {
      tp::RawBatchWriter w(p);
      begin(w);
      tp::RawBatchMessage b;
      b.group = "g";
      b.samples.resize(256);
      long long k = 0;
      for (; Clock::now() < stop; ++k) {
        if (mode == "batch-new") b.group = "g" + std::to_string(k);
        if (mode == "batch-turn") b.group = "g" + std::to_string(k % groups);
        for (std::size_t i = 0; i < b.samples.size(); ++i) {
          s.t_ns = (k + 1) * 1'000'000;
          b.samples[i] = tp::RawMessage{"f" + std::to_string((k * 256 + static_cast<long long>(i)) % 5000), s};
        }
        attempt(w, b, static_cast<long long>(b.samples.size()));
      }
    }
    std::printf("study_flood: %s wrote %lld samples in %.1f s (%lld writes held back past their timeout)\n", mode.c_str(),
                written, seconds, refused);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "study_flood: %s\n", e.what());
    return 1;
  }
  return 0;
}
