// imucal state show FILE [--json] | state convert IN OUT [--force]: a state file of `imucal run
// --state` for people (a summary, or the readable JSON of a compact state) and between its
// encodings (JSON and the compact CBOR with its journal: service/state_compact.hpp).
#include <imucal/service/state_compact.hpp>
#include <imucal/service/state_file.hpp>
#include <imucal/service/text.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"

namespace imucal::app {

namespace {

struct StateArgs {
  std::string file, out;
  bool json = false;
  bool force = false;
};

int fail(const std::string& msg, int code = kExitFailed) {
  std::cerr << "imucal state: " << service::terminalSafe(msg) << "\n";
  return code;
}

/// Loads FILE (either encoding, a compact one with its journal); notes go to stderr.
Result<service::ServiceState, std::string> load(const std::string& path) {
  std::vector<std::string> notes;
  auto st = service::loadStateFile(path, &notes);
  for (const std::string& n : notes) std::cerr << "imucal state: note: " << service::terminalSafe(n) << "\n";
  if (!st) return Unexpected{st.error()};
  if (!st.value()) return Unexpected{path + ": no such file"};
  return std::move(*st.value());
}

int show(const StateArgs& a) {
  auto st = load(a.file);
  if (!st) return fail(st.error());
  if (a.json) {
    auto text = service::encodeState(st.value());
    if (!text) return fail(a.file + ": " + text.error());
    std::cout << text.value();
    return kExitOk;
  }
  std::error_code ec;
  std::string head(3, '\0');
  std::ifstream(a.file, std::ios::binary).read(head.data(), 3);
  const bool compact = service::isCompactState(head);
  const std::string journal = service::compactJournalPath(a.file);
  std::cout << a.file << ": " << (compact ? "compact (CBOR)" : "JSON") << " state of "
            << st.value().sensors.size() << " sensor(s), " << std::filesystem::file_size(a.file, ec) << " bytes";
  if (compact && std::filesystem::exists(journal, ec)) {
    std::cout << " + journal " << std::filesystem::file_size(journal, ec) << " bytes";
  }
  std::cout << "; written by " << (st.value().writer.empty() ? "imucal 0.1" : service::terminalSafe(st.value().writer))
            << "\n";
  for (const service::SensorState& s : st.value().sensors) {
    std::cout << "  " << service::terminalSafe(s.id) << ": " << s.samples << " samples";
    for (Sensor k : kSensors) {
      const service::Accepted& acc = s.accepted[index(k)];
      std::cout << " | " << name(k) << " " << (acc.valid ? (acc.current ? "accepted" : "accepted (not current)") : "none");
      if (acc.valid) std::cout << " v" << acc.version;
    }
    std::cout << "\n";
  }
  return kExitOk;
}

int convert(const StateArgs& a) {
  std::error_code ec;
  if (std::filesystem::equivalent(a.file, a.out, ec)) return fail("IN and OUT are the same file", kExitUsage);
  if (std::filesystem::exists(a.out, ec) && !a.force) {
    return fail(a.out + ": exists (--force writes over it)", kExitUsage);
  }
  auto st = load(a.file);
  if (!st) return fail(st.error() + " (nothing written)");
  if (auto why = service::checkStateWritable(a.out)) return fail(*why);
  auto lock = service::StateLock::acquire(a.out);  // not under a running service
  if (!lock) return fail(lock.error());
  if (auto why = service::saveStateFile(a.out, st.value())) return fail(*why);
  std::cerr << "imucal state: " << service::terminalSafe(a.out) << ": " << st.value().sensors.size() << " sensor(s) written "
            << (service::isCompactStatePath(a.out) ? "compact (CBOR)" : "as JSON") << "\n";
  return kExitOk;
}

}  // namespace

Command addStateCommand(CLI::App& root) {
  auto a = std::make_shared<StateArgs>();
  auto* cmd = root.add_subcommand("state", "Show a state file of `imucal run --state`, or convert it between JSON and compact");
  cmd->footer("A state saved to a FILE named *.cbor is compact: the JSON file's document in CBOR (about half\n"
              "the size, every number bit-exact) with a journal FILE.cbor.journal of the incremental saves\n"
              "(docs/formats.md). Both encodings load whatever the name; the name decides how a state is\n"
              "saved. Exit code 0, 1 when the file cannot be read or written, 2 for bad usage.");
  cmd->require_subcommand(1);
  auto* show_cmd = cmd->add_subcommand("show", "A summary of the state (--json: the whole state as JSON on stdout)");
  show_cmd->add_option("FILE", a->file, "A state file (JSON or compact)")->required();
  show_cmd->add_flag("--json", a->json, "Print the state file's JSON document (as `imucal run --state x.json` writes it)");
  auto* convert_cmd = cmd->add_subcommand("convert", "Write the state of IN to OUT, compact if OUT ends in .cbor, else JSON");
  convert_cmd->add_option("IN", a->file, "A state file (JSON or compact, with its journal)")->required();
  convert_cmd->add_option("OUT", a->out, "The file to write (atomically; *.cbor: compact)")->required();
  convert_cmd->add_flag("--force", a->force, "Write over OUT if it exists");
  Command c;
  c.cmd = cmd;
  c.run = [a, show_cmd] { return show_cmd->parsed() ? show(*a) : convert(*a); };
  return c;
}

}  // namespace imucal::app
