#pragma once
// How a global solve ends: its report gets a status, a message and the wall time since the call
// began, all three at once, so that no early return leaves the time unset.
#include <chrono>
#include <string>
#include <utility>

namespace srslam {

// Sets report.status, report.message and report.solve_time_ms (since `started`); returns a copy.
template <typename Report, typename Status>
Report finish_solve(Report& report, Status status, std::string message,
                    std::chrono::steady_clock::time_point started) {
  report.status = status;
  report.message = std::move(message);
  report.solve_time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
  return report;
}

}  // namespace srslam
