#pragma once
// Outcome of a factor operation (docs/algorithm.md §6): numerical failure is an event the filter
// handles and counts, not an exception or a crash. failed_index names the row (state index)
// whose pivot would have become non-positive, so the caller can log where it happened.
#include <Eigen/Core>

namespace srslam {

// A downdate whose pivot keeps less than this of its diagonal, squared, is refused as a failure:
// a hyperbolic rotation amplifies rounding by about s²/pivot², so a pivot of 1e-8 of its
// diagonal would pass with a factor accurate to nothing. At 1e-10 the loss stays within six of
// the sixteen digits, and the filter redoes the step in its central form instead (counted).
constexpr double kMinRelativePivotSquared = 1e-10;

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
