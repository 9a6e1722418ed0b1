#pragma once
// Ctrl-C and SIGTERM stop a run between two frames instead of killing it mid-write: the signal
// only sets a flag, the frame loops look at it, and the run then flushes what is done (the
// submaps closed so far are already on disk), says "completed": false and exits with 128 + the
// signal's number. `srslam run --resume OUT` goes on from the last closed submap.
#include <stdexcept>
#include <string>

namespace srslam {

// Installs the handlers for SIGINT and SIGTERM while alive; the previous ones come back after.
class StopOnSignals {
 public:
  StopOnSignals();
  ~StopOnSignals();
  StopOnSignals(const StopOnSignals&) = delete;
  StopOnSignals& operator=(const StopOnSignals&) = delete;
};

// The signal that asked the run to stop, or 0.
int stop_requested();

// Thrown once an interrupted run has flushed its outputs; main turns it into its exit status.
class RunInterrupted : public std::runtime_error {
 public:
  RunInterrupted(const std::string& what, int signal) : std::runtime_error(what), signal_(signal) {}
  int signal() const { return signal_; }

 private:
  int signal_;
};

}  // namespace srslam
