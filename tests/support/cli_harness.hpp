// Helpers of the end-to-end command-line tests, which run the built executables as child processes:
//   readFile, writeFile     a whole file as text, and a file replaced by a text;
//   spawnChild, waitChild   posix_spawn with stdin/stdout/stderr opened on files (Redirect), and
//                           wait4 (retrying on EINTR) into a Finished: exit code, signal, peak
//                           memory, and the stdout and stderr the child wrote to its files;
//   catchesSignal           whether a process has installed a handler for a signal;
//   signalChild             kill() that refuses a pid <= 0: kill(-1, s) signals every process of
//                           the user and kill(0, s) the test's own process group;
//   CliTest                 a fixture with a folder of its own per test and process (ctest runs
//                           tests in parallel), removed afterwards, and run()/start() of `imucal`.
// Header-only; every target of tests/ has IMUCAL_BINARY_DIR and this folder on its include path.
#pragma once

#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace imucal::test {

/// The built `imucal` executable.
inline const std::string kImucal = IMUCAL_BINARY_DIR "/imucal";

inline std::string readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

inline void writeFile(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
}

/// The header line and the first `rows` data rows of a CSV file (a part of a real recording).
inline void copyHeadRows(const std::filesystem::path& in_path, const std::filesystem::path& out_path, int rows) {
  std::ifstream in(in_path);
  std::ofstream out(out_path);
  std::string line;
  for (int i = 0; i < rows + 1 && std::getline(in, line); ++i) out << line << '\n';
}

/// The header line and the data rows after the first `skip` of a CSV file.
inline void copyTailRows(const std::filesystem::path& in_path, const std::filesystem::path& out_path, int skip) {
  std::ifstream in(in_path);
  std::ofstream out(out_path);
  std::string line;
  for (int i = 0; std::getline(in, line); ++i) {
    if (i == 0 || i > skip) out << line << '\n';
  }
}

/// Where a child's standard streams go: the file each is opened on (stdout and stderr are created
/// or truncated); an empty path leaves that stream inherited from the test.
struct Redirect {
  std::filesystem::path in = "/dev/null";
  std::filesystem::path out = "/dev/null";
  std::filesystem::path err = "/dev/null";
};

/// A started child process.
struct Child {
  pid_t pid = -1;  ///< -1 when it could not be started or has been waited for
  std::filesystem::path out;  ///< the file of its stdout (or /dev/null, or empty: inherited)
  std::filesystem::path err;  ///< the file of its stderr, likewise
};

/// A child that has ended.
struct Finished {
  int exit_code = -1;   ///< its exit status, or -1 when it did not exit normally
  int signal = 0;       ///< the signal that ended it, or 0
  long max_rss_kb = 0;  ///< its peak resident set size [KiB]
  std::string out;      ///< what it wrote to its stdout file (empty for /dev/null or inherited)
  std::string err;      ///< what it wrote to its stderr file, likewise
};

/// Starts the program argv[0] (a path) with the arguments argv[1..]. env entries "NAME=value"
/// replace or add to the test's environment. A failure to start is a test failure (pid -1).
inline Child spawnChild(const std::vector<std::string>& argv, const Redirect& io,
                        const std::vector<std::string>& env = {}) {
  std::vector<std::string> argv_s = argv;
  std::vector<char*> argv_p;
  for (std::string& s : argv_s) argv_p.push_back(s.data());
  argv_p.push_back(nullptr);
  std::vector<std::string> env_s;
  std::vector<char*> env_p;
  if (!env.empty()) {
    for (char** e = environ; *e != nullptr; ++e) {
      const std::string v = *e;
      bool replaced = false;
      for (const std::string& n : env) replaced = replaced || v.rfind(n.substr(0, n.find('=')) + "=", 0) == 0;
      if (!replaced) env_s.push_back(v);
    }
    env_s.insert(env_s.end(), env.begin(), env.end());
    for (std::string& s : env_s) env_p.push_back(s.data());
    env_p.push_back(nullptr);
  }

  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (!io.in.empty()) posix_spawn_file_actions_addopen(&fa, 0, io.in.c_str(), O_RDONLY, 0);
  if (!io.out.empty()) posix_spawn_file_actions_addopen(&fa, 1, io.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (!io.err.empty()) posix_spawn_file_actions_addopen(&fa, 2, io.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  Child c{-1, io.out, io.err};
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv_p[0], &fa, nullptr, argv_p.data(), env.empty() ? environ : env_p.data());
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    ADD_FAILURE() << "cannot start " << argv.front() << ": " << std::strerror(rc);
  } else {
    c.pid = pid;
  }
  return c;
}

/// kill(pid, sig) for a child; a pid <= 0 is refused (a test failure, -1 with errno ESRCH).
inline int signalChild(pid_t pid, int sig) {
  if (pid <= 0) {
    ADD_FAILURE() << "refusing kill(" << pid << ", " << sig << "): no such child";
    errno = ESRCH;
    return -1;
  }
  return ::kill(pid, sig);
}

/// Whether the process has a handler for sig installed (its /proc/PID/status SigCgt mask): false
/// for a process still in the dynamic loader, before any of its own code ran.
inline bool catchesSignal(pid_t pid, int sig) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("SigCgt:", 0) == 0) return ((std::stoull(line.substr(7), nullptr, 16) >> (sig - 1)) & 1U) != 0;
  }
  return false;
}

/// Waits for the child to end (retrying on EINTR), sets its pid to -1 and reads its output files.
/// A child that was not started gives the default Finished (exit code -1) at once.
inline Finished waitChild(Child& c) {
  Finished f;
  if (c.pid <= 0) return f;
  int status = 0;
  rusage ru{};
  pid_t w = -1;
  while ((w = ::wait4(c.pid, &status, 0, &ru)) < 0 && errno == EINTR) {
  }
  if (w != c.pid) {
    ADD_FAILURE() << "wait4(" << c.pid << "): " << std::strerror(errno);
    return f;
  }
  c.pid = -1;
  if (WIFEXITED(status)) f.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) f.signal = WTERMSIG(status);
  f.max_rss_kb = ru.ru_maxrss;
  auto text = [](const std::filesystem::path& p) {
    return p.empty() || p == "/dev/null" ? std::string() : readFile(p);
  };
  f.out = text(c.out);
  f.err = text(c.err);
  return f;
}

/// A fixture with a folder of its own, dir_ = <temp>/imucal_tests.<pid>.<suite>.<test>: created
/// empty by SetUp, removed by TearDown (kept after a failure when keep_dir_on_failure_ is set).
class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = "imucal_tests." + std::to_string(static_cast<long>(::getpid())) + "." +
                       info->test_suite_name() + "." + info->name();
    for (char& ch : name) {
      if (ch == '/') ch = '_';  // parameterised names
    }
    dir_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    if (!(keep_dir_on_failure_ && HasFailure())) std::filesystem::remove_all(dir_, ec);
  }

  [[nodiscard]] std::filesystem::path file(const std::string& name) const { return dir_ / name; }

  /// Starts `imucal args...` with stdin from /dev/null, stdout to the file run<k>.stdout of the
  /// folder (to /dev/null when capture_stdout_ is false) and stderr to run<k>.stderr.
  Child start(const std::vector<std::string>& args, const std::vector<std::string>& env = {}) {
    const std::string k = std::to_string(runs_++);
    std::vector<std::string> argv{kImucal};
    argv.insert(argv.end(), args.begin(), args.end());
    Redirect io;
    if (capture_stdout_) io.out = file("run" + k + ".stdout");
    io.err = file("run" + k + ".stderr");
    return spawnChild(argv, io, env);
  }

  /// Runs `imucal args...` as start() does, to its end.
  Finished run(const std::vector<std::string>& args, const std::vector<std::string>& env = {}) {
    Child c = start(args, env);
    return waitChild(c);
  }

  /// Runs a command that must succeed and print JSON; returns the parsed document (Json is
  /// nlohmann::json: a template, so that this header needs no JSON library).
  template <class Json>
  Json runJsonAs(const std::vector<std::string>& args) {
    const Finished r = run(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    Json j = Json::parse(r.out, nullptr, /*allow_exceptions=*/false);
    EXPECT_FALSE(j.is_discarded()) << "not JSON:\n" << r.out;
    return j;
  }

  std::filesystem::path dir_;
  int runs_ = 0;
  bool capture_stdout_ = true;
  bool keep_dir_on_failure_ = false;
};

}  // namespace imucal::test
