#pragma once
// Outcome of a factor operation (docs/algorithm.md §6): numerical failure is an event the filter
// handles and counts, not an exception or a crash. failed_index names the row (state index)
// whose pivot would have become non-positive, so the caller can log where it happened.
#include <Eigen/Core>

namespace srslam {

struct FactorStatus {
  bool ok = true;
  Eigen::Index failed_index = -1;

  static FactorStatus success() { return FactorStatus{}; }
  static FactorStatus failure(Eigen::Index i) {
    FactorStatus status;
    status.ok = false;
    status.failed_index = i;
    return status;
  }
};

}  // namespace srslam
