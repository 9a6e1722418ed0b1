#include "apps/pipeline/progress_bar.hpp"

#include <unistd.h>

#include <cstdio>

namespace srslam {

bool stderr_is_terminal() { return isatty(STDERR_FILENO) == 1; }

ProgressBar::ProgressBar(long total, bool enabled)
    : total_(total), enabled_(enabled), start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

void ProgressBar::update(long done, const std::string& note) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (done < total_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  const double s = std::chrono::duration<double>(now - start_).count();
  const double fps = s > 0 ? done / s : 0.0;
  const double eta = fps > 0 ? (total_ - done) / fps : 0.0;
  const int width = 30, filled = total_ > 0 ? static_cast<int>(width * done / total_) : width;
  std::string bar(static_cast<size_t>(filled), '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r[%s] %ld/%ld  %.0f frames/s  ETA %.0f s  %s\033[K", bar.c_str(), done, total_, fps, eta,
               note.c_str());
  std::fflush(stderr);
}

void ProgressBar::finish() {
  if (enabled_) std::fprintf(stderr, "\n");
}

}  // namespace srslam
