#include "apps/pipeline/stop_request.hpp"

#include <atomic>
#include <csignal>

namespace srslam {
namespace {

std::atomic<int> requested{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler writes it");

struct sigaction previous_int, previous_term;

extern "C" void on_stop_signal(int signal) { requested.store(signal); }

}  // namespace

StopOnSignals::StopOnSignals() {
  requested.store(0);
  struct sigaction a {};
  a.sa_handler = on_stop_signal;
  sigemptyset(&a.sa_mask);
  sigaction(SIGINT, &a, &previous_int);
  sigaction(SIGTERM, &a, &previous_term);
}

StopOnSignals::~StopOnSignals() {
  sigaction(SIGINT, &previous_int, nullptr);
  sigaction(SIGTERM, &previous_term, nullptr);
}

int stop_requested() { return requested.load(); }

}  // namespace srslam
