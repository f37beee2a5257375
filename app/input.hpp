#pragma once
// Command-line options for reading sample files, shared by every command that reads one.
#include "sample_input.hpp"

#include <CLI/CLI.hpp>

namespace imucal::app {

/// Adds --units, --device, --accel-range, --gyro-range, --mag-bits, --accel-lsb-per-g,
/// --gyro-lsb-per-dps, --mag-lsb-per-uT, --columns, --skip-bad and --keep-zero-rows to a command.
void addInputOptions(CLI::App& cmd, InputOptions& opt);

}  // namespace imucal::app
