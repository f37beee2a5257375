#include "progress.hpp"
#include "terminal_text.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace imucal::app {

namespace {
constexpr auto kRedraw = std::chrono::milliseconds(100);
constexpr int kBarWidth = 30;

bool forced() {
  const char* env = std::getenv("IMUCAL_PROGRESS");
  return env != nullptr && std::strcmp(env, "1") == 0;
}
}  // namespace

bool Progress::enabled() {
  if (const char* env = std::getenv("IMUCAL_PROGRESS"); env != nullptr && *env != '\0') {
    if (std::strcmp(env, "0") == 0) return false;
    if (std::strcmp(env, "1") == 0) return true;
  }
  return ::isatty(STDERR_FILENO) == 1;
}

Progress::Progress(std::string label, std::uint64_t total)
    : label_(terminalSafe(label)), total_(total), on_(enabled()) {  // a file name: printed by stdio
  start_ = std::chrono::steady_clock::now();
  // The first draw waits one interval: a job that ends sooner shows nothing (unless forced).
  next_draw_ = forced() ? start_ : start_ + kRedraw;
}

Progress::~Progress() { finish(); }

void Progress::update(std::uint64_t done, std::uint64_t total) {
  done_ = done;
  total_ = total;
  if (!on_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  if (now < next_draw_) return;
  next_draw_ = now + kRedraw;
  draw(done);
}

void Progress::draw(std::uint64_t done) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  char line[256];
  if (total_ > 0) {
    const double f = std::clamp(static_cast<double>(done) / static_cast<double>(total_), 0.0, 1.0);
    const int fill = static_cast<int>(f * kBarWidth + 0.5);
    char bar[kBarWidth + 1];
    for (int i = 0; i < kBarWidth; ++i) bar[i] = i < fill ? '#' : '.';
    bar[kBarWidth] = '\0';
    std::snprintf(line, sizeof line, "\r%s [%s] %3.0f %% (%llu) %.1f s", label_.c_str(), bar,
                  100.0 * f, static_cast<unsigned long long>(done), elapsed);
  } else {
    std::snprintf(line, sizeof line, "\r%s %llu %.1f s", label_.c_str(),
                  static_cast<unsigned long long>(done), elapsed);
  }
  std::fputs(line, stderr);
  // Clear what a longer previous line left behind.
  std::fputs("\x1b[K", stderr);
  std::fflush(stderr);
  drawn_ = true;
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (!on_ || !drawn_) return;
  if (total_ > 0) done_ = std::max(done_, total_);
  draw(done_);
  std::fputs("\n", stderr);
  std::fflush(stderr);
}

}  // namespace imucal::app
