#include "dds_options.hpp"

#include <imucal/transport/security.hpp>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <system_error>

#include "commands.hpp"

namespace imucal::app {

void addSecurityOptions(CLI::App& cmd, SecurityOptions& o, const char* default_use) {
  CLI::Option* dir = cmd.add_option(
      "--security", o.dir,
      "DDS Security: join the domain authenticated, access-controlled and encrypted with the files of this "
      "folder (made by `imucal security init DIR`; docs/security.md); needs --role");
  CLI::Option* role = cmd.add_option(
      "--role", o.role,
      std::string("The identity in --security's folder: service, source, app, bench, or one added (") + default_use + ")");
  dir->needs(role);
  role->needs(dir);
  role->check([](const std::string& r) { return transport::roleNameProblem(r).value_or(""); });
}

int applySecurityOptions(const SecurityOptions& o, const char* command) {
  if (o.dir.empty()) return kExitOk;
  std::error_code ec;
  if (!std::filesystem::is_directory(o.dir, ec)) {
    std::cerr << "imucal " << command << ": --security " << o.dir
              << ": no such folder (make it with `imucal security init " << o.dir << "`)\n";
    return kExitUsage;
  }
  const transport::SecurityFiles files = transport::securityFiles(o.dir, o.role);
  const auto now = std::chrono::duration_cast<std::chrono::seconds>(
                       std::chrono::system_clock::now().time_since_epoch())
                       .count();
  if (auto why = transport::securityProblem(files, now)) {
    std::cerr << "imucal " << command << ": --security " << o.dir << " --role " << o.role << ": " << *why << '\n';
    return kExitUsage;
  }
  transport::setProcessSecurity(files);
  return kExitOk;
}

}  // namespace imucal::app
