#include "plot.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace imucal::app::report {

namespace fs = std::filesystem;

// --- Table -----------------------------------------------------------------------------------

Table::Table(std::vector<std::string> names) : names_(std::move(names)), cols_(names_.size()) {}

void Table::addColumn(std::string name, std::vector<double> values) {
  if (!cols_.empty() && values.size() != cols_.front().size()) {
    throw std::logic_error("Table::addColumn: column '" + name + "' has another length");
  }
  names_.push_back(std::move(name));
  cols_.push_back(std::move(values));
}

std::size_t Table::col(const std::string& name) const {
  for (std::size_t i = 0; i < names_.size(); ++i) {
    if (names_[i] == name) return i + 1;
  }
  throw std::out_of_range("Table::col: no column '" + name + "'");
}

void Table::addRow(const std::vector<double>& row) {
  if (row.size() != cols_.size()) throw std::logic_error("Table::addRow: wrong row size");
  for (std::size_t i = 0; i < row.size(); ++i) cols_[i].push_back(row[i]);
}

std::string Table::csv() const {
  std::string out;
  for (std::size_t i = 0; i < names_.size(); ++i) {
    if (i > 0) out += ',';
    out += names_[i];
  }
  out += '\n';
  char buf[64];
  for (std::size_t r = 0; r < rows(); ++r) {
    for (std::size_t c = 0; c < cols_.size(); ++c) {
      if (c > 0) out += ',';
      const double v = cols_[c][r];
      if (!std::isfinite(v)) continue;  // missing
      const auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 10);
      out.append(buf, res.ptr);
    }
    out += '\n';
  }
  return out;
}

// --- look of a figure ------------------------------------------------------------------------

std::size_t thinningStride(std::size_t n, std::size_t max) { return max == 0 || n <= max ? 1 : (n + max - 1) / max; }

std::string faintColour(const std::string& rgb, double transparency) {
  const int a = static_cast<int>(std::lround(std::clamp(transparency, 0.0, 1.0) * 255.0));
  char buf[8];
  std::snprintf(buf, sizeof buf, "%02X", a);
  const std::string hex = !rgb.empty() && rgb.front() == '#' ? rgb.substr(1) : rgb;
  return std::string("lc rgb '#") + buf + hex + "'";
}

Band runningBand(const std::vector<double>& t, const std::vector<double>& y, std::size_t windows, double lo_q,
                 double hi_q) {
  Band b;
  const std::size_t n = std::min(t.size(), y.size());
  if (n == 0 || windows == 0) return b;
  windows = std::min(windows, n);
  std::vector<double> w;
  const auto quantile = [&w](double q) {
    // The q-quantile by linear interpolation between order statistics (w is sorted).
    const double pos = q * static_cast<double>(w.size() - 1);
    const auto i = static_cast<std::size_t>(pos);
    const double f = pos - static_cast<double>(i);
    return i + 1 < w.size() ? w[i] + f * (w[i + 1] - w[i]) : w[i];
  };
  for (std::size_t k = 0; k < windows; ++k) {
    const std::size_t a = k * n / windows;
    const std::size_t e = (k + 1) * n / windows;
    w.clear();
    double ts = 0.0;
    for (std::size_t i = a; i < e; ++i) {
      ts += t[i];
      if (std::isfinite(y[i])) w.push_back(y[i]);
    }
    b.t.push_back(ts / static_cast<double>(e - a));
    if (w.empty()) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      b.lo.push_back(nan);
      b.median.push_back(nan);
      b.hi.push_back(nan);
      continue;
    }
    std::sort(w.begin(), w.end());
    b.lo.push_back(quantile(lo_q));
    b.median.push_back(quantile(0.5));
    b.hi.push_back(quantile(hi_q));
  }
  return b;
}

void alignPanels(Figure& fig, double left, double right) {
  for (Panel& p : fig.panels) {
    p.set.insert(p.set.begin(), "set lmargin at screen " + std::to_string(left) + "; set rmargin at screen " +
                                    std::to_string(right));
  }
}

// --- Figure ----------------------------------------------------------------------------------

std::size_t Figure::addTable(Table t, std::string part, std::string comment) {
  tables.push_back(std::move(t));
  table_parts.push_back(std::move(part));
  table_comments.push_back(std::move(comment));
  return tables.size() - 1;
}

std::string Figure::tableFile(std::size_t k) const {
  if (tables.size() == 1) return name + ".csv";
  return name + "_" + table_parts.at(k) + ".csv";
}

std::string gpQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "''";
    else if (c == '\n') out += ' ';
    else out += c;
  }
  out += "'";
  return out;
}

namespace {

std::string panelBody(const Figure& fig, const Panel& p, bool single) {
  std::ostringstream s;
  s << "unset label; unset arrow; unset object; unset logscale; unset parametric\n"
       "set autoscale; set size noratio; set grid; set key default; "
    << kKeyBelow << "\n"
    << "set format x '%g'; set format y '%g'\n"
       "unset y2tics; set ytics mirror; set style fill empty; unset mxtics; unset mytics\n"
       "unset lmargin; unset rmargin\n";
  const std::string& title = single && p.title.empty() ? fig.title : p.title;
  s << "set title " << gpQuote(title) << "\n";
  s << "set xlabel " << gpQuote(p.xlabel) << "\nset ylabel " << gpQuote(p.ylabel) << "\n";
  if (p.logx) s << "set logscale x\n";
  if (p.logy) s << "set logscale y\n";
  if (p.equal_axes) s << "set size ratio -1\n";
  if (p.parametric) s << "set parametric; set trange [0:2*pi]\n";
  for (const std::string& c : p.set) s << c << "\n";
  s << "plot ";
  bool first = true;
  for (const Curve& c : p.curves) {
    if (!first) s << ", \\\n     ";
    first = false;
    s << gpQuote(fig.tableFile(c.table)) << " skip 1 using " << c.using_ << " with "
      << c.style << ' ' << (c.title.empty() ? std::string("notitle") : "title " + gpQuote(c.title));
  }
  for (const FunctionCurve& f : p.functions) {
    if (!first) s << ", \\\n     ";
    first = false;
    s << f.expression << " with " << f.style << ' '
      << (f.title.empty() ? std::string("notitle") : "title " + gpQuote(f.title));
  }
  s << "\n";
  return s.str();
}

std::string figureBody(const Figure& fig) {
  std::ostringstream s;
  const bool single = fig.panels.size() == 1;
  if (!single) {
    s << "set multiplot layout " << fig.rows << "," << fig.cols << " title " << gpQuote(fig.title)
      << "\n";
  }
  for (const Panel& p : fig.panels) s << panelBody(fig, p, single);
  if (!single) s << "unset multiplot\n";
  return s.str();
}

}  // namespace

std::string gnuplotScript(const Figure& fig, const std::string& png_terminal) {
  std::ostringstream s;
  s << "# imucal report figure '" << fig.name << "': " << fig.title << "\n"
    << "# Run `gnuplot " << fig.name << ".gp` in this folder to redraw " << fig.name << ".png and "
    << fig.name << ".svg from the CSV data beside it.\n";
  // What each table is: the CSV itself holds only its header line and the rows.
  for (std::size_t k = 0; k < fig.tables.size(); ++k) {
    const std::string& comment = fig.table_comments.at(k);
    if (comment.empty()) continue;
    s << "# " << fig.tableFile(k) << ":\n";
    std::istringstream lines(comment);
    for (std::string line; std::getline(lines, line);) s << "#   " << line << "\n";
  }
  s
    << "set datafile separator ','\n"
    << "set encoding utf8\n";
  const std::string body = figureBody(fig);
  s << "set terminal " << png_terminal << " size " << fig.width << "," << fig.height
    << " noenhanced font 'DejaVu Sans,10'\n"
    << "set output " << gpQuote(fig.name + ".png") << "\n"
    << body << "set output\n"
    << "set terminal svg size " << fig.width << "," << fig.height
    << " noenhanced font 'DejaVu Sans,10' background '#ffffff'\n"
    << "set output " << gpQuote(fig.name + ".svg") << "\n"
    << body << "set output\n";
  return s.str();
}

// --- running gnuplot -------------------------------------------------------------------------

namespace {

bool isExecutable(const fs::path& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(p.c_str(), X_OK) == 0;
}

struct ChildResult {
  int exit_code = -1;   ///< exit status, -1 if killed by a signal or not started
  int signal = 0;
  std::string err;      ///< its stderr
  std::string start_error;
};

/// Runs program with args in dir, stdin and stdout from/to /dev/null, stderr captured.
ChildResult runChild(const std::string& program, const std::vector<std::string>& args,
                     const fs::path& dir) {
  ChildResult r;
  int pipefd[2];
  if (::pipe(pipefd) != 0) {
    r.start_error = std::string("pipe: ") + std::strerror(errno);
    return r;
  }
  std::vector<std::string> argv_s{program};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) {
    r.start_error = std::string("fork: ") + std::strerror(errno);
    ::close(pipefd[0]);
    ::close(pipefd[1]);
    return r;
  }
  if (pid == 0) {
    // Child: only async-signal-safe calls until exec.
    ::close(pipefd[0]);
    const int devnull = ::open("/dev/null", O_RDWR);
    if (devnull >= 0) {
      ::dup2(devnull, 0);
      ::dup2(devnull, 1);
    }
    ::dup2(pipefd[1], 2);
    if (!dir.empty() && ::chdir(dir.c_str()) != 0) ::_exit(126);
    ::execv(program.c_str(), argv.data());
    ::_exit(127);
  }
  ::close(pipefd[1]);
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(pipefd[0], buf, sizeof buf);
    if (n > 0) {
      if (r.err.size() < 65536) r.err.append(buf, static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    break;
  }
  ::close(pipefd[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  return r;
}

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

}  // namespace

Result<Gnuplot, std::string> findGnuplot(const std::string& program) {
  const std::string install =
      "; install it (Debian: apt-get install gnuplot-nox) or name it with --gnuplot PATH";
  Gnuplot g;
  if (program.find('/') != std::string::npos) {
    if (!isExecutable(program)) return Unexpected{"gnuplot '" + program + "' is not an executable file" + install};
    g.program = fs::absolute(program).string();
  } else {
    const char* path = std::getenv("PATH");
    std::istringstream dirs(path != nullptr ? path : "");
    for (std::string d; std::getline(dirs, d, ':');) {
      if (d.empty()) d = ".";
      const fs::path candidate = fs::path(d) / program;
      if (isExecutable(candidate)) {
        g.program = fs::absolute(candidate).string();
        break;
      }
    }
    if (g.program.empty()) return Unexpected{"'" + program + "' not found on PATH" + install};
  }
  // Which PNG terminal: pngcairo (gnuplot-nox has it in Debian 12), else libgd's png.
  for (const char* term : {"pngcairo", "png"}) {
    const ChildResult r = runChild(g.program, {"-e", std::string("set terminal ") + term}, {});
    if (!r.start_error.empty()) return Unexpected{"cannot run " + g.program + ": " + r.start_error};
    if (r.exit_code == 127) return Unexpected{"cannot run " + g.program + install};
    if (r.exit_code == 0 && r.err.find("unknown") == std::string::npos &&
        r.err.find("invalid") == std::string::npos) {
      g.png_terminal = term;
      return g;
    }
  }
  return Unexpected{g.program + " has neither the pngcairo nor the png terminal"};
}

Result<bool, std::string> renderFigure(const Figure& fig, const fs::path& dir,
                                       const Gnuplot& gnuplot, std::string& warnings) {
  auto write = [&](const std::string& file, const std::string& text) { return writeTextFile(dir / file, text); };
  for (std::size_t k = 0; k < fig.tables.size(); ++k) {
    auto w = write(fig.tableFile(k), fig.tables[k].csv());
    if (!w) return w;
  }
  const std::string script = fig.name + ".gp";
  if (auto w = write(script, gnuplotScript(fig, gnuplot.png_terminal)); !w) return w;
  const ChildResult r = runChild(gnuplot.program, {script}, dir);
  if (!r.start_error.empty()) return Unexpected{"cannot run gnuplot: " + r.start_error};
  if (r.exit_code == 127) return Unexpected{"cannot run " + gnuplot.program};
  if (r.signal != 0) {
    return Unexpected{"gnuplot was killed by signal " + std::to_string(r.signal) + " on " + script + fullDiskHint(dir)};
  }
  if (r.exit_code != 0) {
    return Unexpected{"gnuplot failed (exit " + std::to_string(r.exit_code) + ") on " + script + " (figure '" +
                      fig.name + "')" + fullDiskHint(dir) + ":\n" + trimmed(r.err)};
  }
  for (const char* ext : {".png", ".svg"}) {
    std::error_code ec;
    if (fs::file_size(dir / (fig.name + ext), ec) == 0 || ec) {
      return Unexpected{"gnuplot wrote no " + fig.name + ext + " from " + script + fullDiskHint(dir) + "\n" + trimmed(r.err)};
    }
  }
  if (!r.err.empty()) warnings += fig.name + ": " + trimmed(r.err) + "\n";
  return true;
}

Result<bool, std::string> writeTextFile(const fs::path& path, const std::string& text) {
  auto failed = [&](const char* what) -> Result<bool, std::string> {
    return Unexpected{std::string(what) + " " + path.string() + ": " + std::strerror(errno)};
  };
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return failed("cannot create");
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      if (n == 0) errno = ENOSPC;
      const int e = errno;
      ::close(fd);
      errno = e;
      return failed("cannot write");
    }
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) return failed("cannot write");  // NFS and the like report late
  return true;
}

std::string fullDiskHint(const fs::path& dir) {
  struct statvfs st {};
  if (::statvfs(dir.c_str(), &st) != 0 || st.f_bavail > 0) return {};
  return " (the file system of " + dir.string() + " is full)";
}

}  // namespace imucal::app::report
