#pragma once
// Outcome of adding or deleting features. As with FactorStatus (docs/algorithm.md §6), a failure is
// an event the filter handles and counts, never an exception or an assert: the state and its
// covariance are left exactly as they were, so the caller can retry in another form.
#include <Eigen/Core>
#include <string>

namespace srslam {

struct FeatureStatus {
  enum class Code {
    ok,
    bad_input,          // shapes, ids or parameters the operation cannot take
    not_unprojectable,  // a pixel (or a sigma point of it) has no ray through the lens model
    downdate_failed,    // the W0 downdate would make a pivot non-positive (indefinite covariance)
    not_semidefinite,   // the dense covariance has a negative pivot beyond rounding
  };
  bool ok = true;
  Code code = Code::ok;
  Eigen::Index failed_index = -1;  // the batch index of the feature, or the state row
  std::string what;

  static FeatureStatus success() { return FeatureStatus{}; }
  static FeatureStatus failure(Code code, Eigen::Index index, std::string what) {
    FeatureStatus s;
    s.ok = false;
    s.code = code;
    s.failed_index = index;
    s.what = std::move(what);
    return s;
  }
};

}  // namespace srslam
