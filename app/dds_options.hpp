#pragma once
// --security DIR --role NAME, the DDS Security options of every DDS command (run, echo, record,
// simulate --publish): one definition, one check (docs/security.md).
#include <CLI/CLI.hpp>

#include <string>

namespace imucal::app {

struct SecurityOptions {
  std::string dir;   ///< --security: a folder made by `imucal security init` ("" = no security)
  std::string role;  ///< --role: the identity in it (service, source, app, bench, or one added)
};

/// Adds --security and --role (each needs the other) to cmd; default_use: the role the command
/// usually takes, for the help.
void addSecurityOptions(CLI::App& cmd, SecurityOptions& o, const char* default_use);

/// With --security: checks DIR and the role's files (present, readable, certificates valid now)
/// and makes them the identity of every participant of this process (transport::
/// setProcessSecurity). Returns 0, or prints "imucal COMMAND: ..." naming the file and returns
/// kExitUsage.
int applySecurityOptions(const SecurityOptions& o, const char* command);

}  // namespace imucal::app
