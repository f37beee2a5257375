// study_flood: the processes of the flood study, for the reader's bound on keys (docs/dds.md, "A
// reader's bound on keys"; scripts/flood_study.sh runs them against `imucal run --source dds`
// or against the plain readers below, and prints memory as it goes).
//
//   study_flood --domain D [--mode MODE] [--seconds 15] [--groups 4000] [--max-instances N]
//
// Writers (they wait up to 10 s for a reader, then write for --seconds and print how many
// samples they wrote):
//   ids         imucal/raw, a new sensor id for every sample ("h0", "h1", ...), as fast as
//               dds_write lets it
//   batch-one   imucal/raw_batch, one group, every batch 256 entries of sensor ids f0..f4999 in turn
//   batch-new   imucal/raw_batch, a new group for every batch
//   batch-turn  imucal/raw_batch, --groups groups in turn
//   good        imucal/raw, a well-behaved source: 3 sensors g0..g2, one sample a millisecond in turn
// A plain Cyclone reader of imucal/raw, not the transport's (no bound on keys of its own), that
// takes everything for --seconds and prints every 2 s its resident memory, the samples it took of
// the good sensors (g*) and of the others, and Cyclone's count of rejected samples:
//   reader      with --max-instances N > 0: RESOURCE_LIMITS.max_instances N (0: none)
//
// The writers are RELIABLE, KEEP_LAST: a write that Cyclone's flow control holds back beyond the
// reliability's max_blocking_time fails and is counted, and the flood goes on. Loopback only (the
// transport's embedded configuration unless CYCLONEDDS_URI says otherwise).
#include <imucal/transport/transport.hpp>

#include <dds/dds.h>

#include <CLI/CLI.hpp>

#include <array>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>

#include "imucal.h"

namespace {

namespace tp = imucal::transport;
using Clock = std::chrono::steady_clock;

dds_entity_t checked(dds_entity_t e, const char* what) {
  if (e < 0) throw std::runtime_error(std::string(what) + ": " + dds_strretcode(e));
  return e;
}

long residentKb() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}

/// The plain reader: takes everything until `stop`, printing every 2 s.
void plainReader(tp::Participant& p, int max_instances, Clock::time_point stop) {
  const dds_entity_t topic =
      checked(dds_create_topic(p.handle(), &imucal_msg_Raw_desc, tp::kRawTopic, nullptr, nullptr), "creating imucal/raw");
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 256);  // the service's raw reader's depth
  if (max_instances > 0) dds_qset_resource_limits(qos, DDS_LENGTH_UNLIMITED, max_instances, DDS_LENGTH_UNLIMITED);
  const dds_entity_t reader = dds_create_reader(p.handle(), topic, qos, nullptr);
  dds_delete_qos(qos);
  checked(reader, "creating the plain reader of imucal/raw");
  std::array<void*, 64> ptrs{};
  std::array<dds_sample_info_t, 64> infos{};
  long long good = 0, other = 0;
  const auto t0 = Clock::now();
  auto next_print = t0 + std::chrono::seconds(2);
  while (Clock::now() < stop) {
    const dds_return_t n = dds_take(reader, ptrs.data(), infos.data(), ptrs.size(), static_cast<uint32_t>(ptrs.size()));
    for (dds_return_t i = 0; i < n; ++i) {
      if (!infos[static_cast<std::size_t>(i)].valid_data) continue;
      const auto* m = static_cast<const imucal_msg_Raw*>(ptrs[static_cast<std::size_t>(i)]);
      ++(m->sensor_id[0] == 'g' ? good : other);
    }
    if (n > 0) dds_return_loan(reader, ptrs.data(), n);
    if (n <= 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    if (Clock::now() >= next_print) {
      next_print += std::chrono::seconds(2);
      dds_sample_rejected_status_t rejected{};
      (void)dds_get_sample_rejected_status(reader, &rejected);
      std::printf("t = %.0f s: plain reader resident %ld kB; taken %lld of g*, %lld of others; %u rejected\n",
                  std::chrono::duration<double>(Clock::now() - t0).count(), residentKb(), good, other,
                  rejected.total_count);
      std::fflush(stdout);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("The flood study's processes: a peer writing samples under new keys, a well-behaved source, a plain reader");
  unsigned domain = 0;
  std::string mode = "ids";
  double seconds = 15.0;
  unsigned groups = 4000;
  int max_instances = 0;
  app.add_option("--domain", domain, "DDS domain id")->required()->check(CLI::Range(0U, tp::kMaxDomainId));
  app.add_option("--mode", mode, "ids, batch-one, batch-new, batch-turn, good or reader")
      ->check(CLI::IsMember({"ids", "batch-one", "batch-new", "batch-turn", "good", "reader"}));
  app.add_option("--seconds", seconds, "How long to write or read [s]")->check(CLI::Range(0.1, 3600.0));
  app.add_option("--groups", groups, "Groups written in turn by batch-turn")->check(CLI::Range(1U, 1U << 20U));
  app.add_option("--max-instances", max_instances, "reader: RESOURCE_LIMITS.max_instances (0: none)")
      ->check(CLI::Range(0, 1 << 24));
  CLI11_PARSE(app, argc, argv);

  try {
    tp::Participant p(domain);
    const auto span = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    if (mode == "reader") {
      plainReader(p, max_instances, Clock::now() + span);
      return 0;
    }
    imucal::Sample s;
    s.present = static_cast<std::uint8_t>(imucal::Channel::time) | static_cast<std::uint8_t>(imucal::Channel::accel);
    s.accel_g = imucal::Vec3(0.0, 0.0, 1.0);
    long long written = 0;
    long long timed_out = 0;  // writes that flow control held back past their timeout
    const auto attempt = [&](auto& w, const auto& m, long long n) {
      try {
        w.write(m);
        written += n;
      } catch (const tp::Error&) {
        ++timed_out;
      }
    };
    Clock::time_point stop;
    const auto begin = [&](const auto& w) {  // the writing time runs from a reader's arrival
      if (!w.waitForReaders(1, std::chrono::seconds(10))) std::fprintf(stderr, "study_flood: no reader within 10 s\n");
      stop = Clock::now() + span;
    };
    if (mode == "ids" || mode == "good") {
      tp::RawWriter w(p);
      begin(w);
      const bool good = mode == "good";
      // The flood reads the clock every 1024th sample, the good source at every one.
      for (long long k = 0; (!good && (k & 1023) != 0) || Clock::now() < stop; ++k) {
        s.t_ns = (good ? k / 3 + 1 : k + 1) * 1'000'000;
        attempt(w, tp::RawMessage{good ? "g" + std::to_string(k % 3) : "h" + std::to_string(k), s}, 1);
        if (good) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    } else {
      tp::RawBatchWriter w(p);
      begin(w);
      tp::RawBatchMessage b;
      b.group = "g";
      b.samples.resize(256);
      for (long long k = 0; Clock::now() < stop; ++k) {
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
                written, seconds, timed_out);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "study_flood: %s\n", e.what());
    return 1;
  }
  return 0;
}
