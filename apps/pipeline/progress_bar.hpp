#pragma once
// A one-line progress bar with frames/s and ETA on a terminal, redrawn at most ten times a
// second; silent when stderr is not a TTY (logs and CI stay clean).
#include <chrono>
#include <string>

namespace srslam {

class ProgressBar {
 public:
  explicit ProgressBar(long total, bool enabled);
  void update(long done, const std::string& note);
  void finish();

 private:
  long total_;
  bool enabled_;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

// Whether progress should be drawn: stderr is a terminal.
bool stderr_is_terminal();

}  // namespace srslam
