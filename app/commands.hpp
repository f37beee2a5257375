#pragma once
// The imucal subcommands. Each adds itself to the root app and returns how to run it; only
// app/ turns errors into exit codes (0 success, 1 the job failed, 2 bad usage).
#include <CLI/CLI.hpp>

#include "wording.hpp"

#include <functional>
#include <string>

namespace imucal::app {

struct Command {
  CLI::App* cmd = nullptr;
  std::function<int()> run;
  /// The command watches for SIGINT/SIGTERM itself from its start (stop_signals.hpp): run,
  /// record, echo, simulate (--publish). The others get the signals' default action back first.
  bool watches_stop = false;
};

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;
inline constexpr int kExitUsage = 2;
// 130 (SIGINT) and 143 (SIGTERM): a command that runs until stopped, stopped during its start-up,
// before it wrote anything (stop_signals.hpp, stoppedExitCode()).

Command addSimulateCommand(CLI::App& root);
Command addCalibrateCommand(CLI::App& root);
Command addDemoCommand(CLI::App& root);
Command addFit2dCommand(CLI::App& root);
Command addTwoPointCommand(CLI::App& root);
Command addApplyCommand(CLI::App& root);  // cmd_apply.cpp (issue 20)
Command addRecordCommand(CLI::App& root);
Command addGyroCommand(CLI::App& root);  // cmd_gyro.cpp (issue 6)
Command addEchoCommand(CLI::App& root);  // cmd_echo.cpp (issue 4)
Command addReportCommand(CLI::App& root);  // cmd_report.cpp (issue 7)
Command addRunCommand(CLI::App& root);     // cmd_run.cpp (issue 4)
Command addFieldCommand(CLI::App& root);   // cmd_field.cpp (issue 20): the World Magnetic Model
Command addSecurityCommand(CLI::App& root);  // cmd_security.cpp (issue 21): DDS Security files
Command addStateCommand(CLI::App& root);   // cmd_state.cpp (issue 21): show and convert a state file

}  // namespace imucal::app

namespace imucal::sim {
struct GyroCaseOptions;
}
namespace imucal::app {
/// imucal simulate --case stationary|rotation (cmd_gyro.cpp): writes the log and the truth.
int simulateGyroCase(const std::string& scenario, const sim::GyroCaseOptions& options,
                     const std::string& out, const std::string& truth);

}  // namespace imucal::app

namespace imucal::app {
/// A number in [lo, hi] for a floating-point option. Unlike CLI::Range it refuses NaN (which
/// passes every comparison) and names its bounds in short form, not as 300 digits of DBL_MAX.
CLI::Validator finiteRange(double lo, double hi);
/// A finite number above 0 (CLI::PositiveNumber without NaN, inf and the DBL_MAX bound).
CLI::Validator finitePositive();
}  // namespace imucal::app
