// imucal: calibrate 9-DOF IMUs (accelerometer, gyroscope, magnetometer).
#include "commands.hpp"
#include "stop_signals.hpp"
#include "terminal_text.hpp"

#include <imucal/version.hpp>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

namespace {

/// Levenshtein distance: the fewest insertions, deletions and substitutions from a to b.
std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];  // row[i-1][j-1]
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({above + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

/// The root takes no positional argument, so a first argument that is not an option must name a
/// command. One that names none is reported with the closest command when that is at most a
/// third of the word's letters away ("imucal: unknown command 'calibrat'; did you mean
/// 'calibrate'?"); returns whether it was reported.
bool reportUnknownCommand(const CLI::App& root, int argc, char** argv) {
  if (argc < 2 || argv[1][0] == '-') return false;
  const std::string word = argv[1];
  std::string closest;
  std::size_t closest_distance = std::numeric_limits<std::size_t>::max();
  for (const CLI::App* sub : root.get_subcommands([](const CLI::App*) { return true; })) {
    if (sub->check_name(word)) return false;
    const std::size_t d = editDistance(word, sub->get_name());
    if (d < closest_distance) {
      closest_distance = d;
      closest = sub->get_name();
    }
  }
  std::cerr << "imucal: unknown command '" << word << "'";
  if (closest_distance <= std::max<std::size_t>(1, word.size() / 3)) {
    std::cerr << "; did you mean '" << closest << "'?";
  }
  std::cerr << "\nRun 'imucal --help' for the list of commands.\n";
  return true;
}

/// Installs the start-up stop handler before the shared libraries' constructors and the static
/// initialisers run (DT_PREINIT_ARRAY: right after the dynamic loader has relocated the program,
/// tens of ms before main() on a loaded machine). Only a signal during the loader's own work is
/// earlier, and that ends the process before any of its code ran (no state touched).
void preinitStopSignals(int /*argc*/, char** /*argv*/, char** /*envp*/) { imucal::app::installStartupStopSignals(); }
[[gnu::section(".preinit_array"), gnu::used]] void (*const kPreinitStopSignals)(int, char**, char**) = preinitStopSignals;

}  // namespace

int main(int argc, char** argv) {
  using namespace imucal::app;
  // First of all (again, if the pre-init step above did it): a SIGINT/SIGTERM from here on is
  // recorded, not fatal, until the command either takes the signals over (run, record, echo,
  // simulate) or gets their default action back.
  installStartupStopSignals();
  // Everything printed through std::cout and std::cerr has its control bytes and invalid UTF-8
  // shown as \xnn (terminal_text.hpp): input text quoted in a message cannot drive the terminal.
  const TerminalSafeStreams terminal_safe;
  CLI::App root{
      "imucal: calibrate 9-DOF IMUs (accelerometer in g, gyroscope in deg/s, magnetometer in uT).\n"
      "Sample files are CSV with a header naming columns from t,ax,ay,az,gx,gy,gz,mx,my,mz,temp\n"
      "(t in s), or headerless with --columns. Run 'imucal COMMAND --help' for each command."};
  root.require_subcommand(1);
  root.footer("Exit codes: 0 success, 1 the job failed, 2 bad usage; 130 (SIGINT) or 143 (SIGTERM):\n"
              "a command that runs until stopped (run, record, echo, simulate --publish) was stopped\n"
              "during its start-up, before it wrote anything.");
  root.set_version_flag("--version", imucal::kVersionText);
  std::vector<Command> commands{addDemoCommand(root), addSimulateCommand(root),
                                addCalibrateCommand(root), addFit2dCommand(root),
                                addTwoPointCommand(root), addApplyCommand(root), addGyroCommand(root),
                                addRecordCommand(root), addEchoCommand(root), addReportCommand(root),
                                addRunCommand(root), addFieldCommand(root),
                                addSecurityCommand(root), addStateCommand(root)};
  if (reportUnknownCommand(root, argc, argv)) return kExitUsage;
  try {
    root.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return root.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return root.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return root.exit(e);
  } catch (const CLI::ParseError& e) {
    root.exit(e);
    return kExitUsage;
  }
  for (const Command& c : commands) {
    if (!c.cmd->parsed()) continue;
    if (!c.watches_stop) {
      if (const int sig = releaseStartupStopSignals()) return exitStoppedAtStartup(c.cmd->get_name(), sig, "nothing done");
    }
    const int rc = c.run();
    // A result that never reached its file (a full disk, a closed pipe) is a failure, not a
    // success with an empty file: both the streams and stdio (printf) are checked.
    std::cout.flush();
    errno = 0;
    const bool stdio_failed = std::fflush(stdout) != 0 || std::ferror(stdout) != 0;
    if ((stdio_failed || std::cout.fail()) && rc == kExitOk) {
      const std::string why = stdio_failed && errno != 0 ? std::string(": ") + std::strerror(errno) : "";
      std::cerr << "imucal: writing the output to stdout failed" << why << '\n';
      return kExitFailed;
    }
    return rc;
  }
  return kExitUsage;
}
