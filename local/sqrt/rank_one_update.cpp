#include "local/sqrt/rank_one_update.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace srslam {
namespace {

using Eigen::Index;

void check_shapes(const char* who, const Eigen::Ref<Eigen::MatrixXd>& S, const Eigen::Ref<Eigen::VectorXd>& v) {
  if (S.rows() != S.cols() || v.size() != S.rows()) {
    throw std::invalid_argument(std::string(who) + ": S must be square and v of its size (S is " +
                                std::to_string(S.rows()) + "x" + std::to_string(S.cols()) + ", v has " +
                                std::to_string(v.size()) + ")");
  }
}

Index first_nonzero(const Eigen::Ref<Eigen::VectorXd>& v, Index end) {
  Index j = 0;
  while (j < end && v(j) == 0.0) ++j;
  return j;
}

// Hyperbolic rotations of rows [first non-zero of v, end). In the mixed form the new row is
// formed first and the new v from it; both coefficients c = r/s ≤ 1 and t = v_j/s < 1 stay
// bounded, which is what makes the downdate stable where the plain hyperbolic form is not.
FactorStatus downdate_rows(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v, Index end) {
  const Index n = S.cols();
  // An exactly zero row is a direction without uncertainty (an inverse-depth anchor copies the
  // camera position, §5); a downdate in the range of SᵀS has no component there, so what v
  // shows at such a row is rounding, dropped rather than failed on when it is that small.
  const double rounding_level = kZeroRowRoundingRelTol * v.norm();
  for (Index j = first_nonzero(v, end); j < end; ++j) {
    const double vj = v(j);
    if (vj == 0.0) continue;
    const double sjj = S(j, j);
    if (sjj == 0.0 && std::abs(vj) <= rounding_level && S.row(j).segment(j, n - j).isZero(0.0)) {
      v(j) = 0.0;
      continue;
    }
    // (s − v)(s + v) keeps the relative accuracy that s² − v² loses when |v| ≈ s.
    const double pivot2 = (sjj - vj) * (sjj + vj);
    if (!(sjj > 0.0) || !(pivot2 > kMinRelativePivotSquared * sjj * sjj) || !std::isfinite(pivot2))
      return FactorStatus::failure(j);
    const double r = std::sqrt(pivot2);
    const double c = r / sjj;
    const double t = vj / sjj;
    S(j, j) = r;
    v(j) = 0.0;
    const Index len = n - j - 1;
    if (len == 0) continue;
    auto row = S.row(j).segment(j + 1, len);
    auto rest = v.segment(j + 1, len);
    row = (row - t * rest.transpose()) / c;
    rest = c * rest - t * row.transpose();
  }
  return FactorStatus::success();
}

}  // namespace

void update_rank1(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v) {
  check_shapes("update_rank1", S, v);
  const Index n = S.cols();
  for (Index j = first_nonzero(v, n); j < n; ++j) {
    const double vj = v(j);
    if (vj == 0.0) continue;
    // Plain Givens, not the mixed form: for an update c = r/s is unbounded when s ≪ |v_j|
    // (a zero-pivot row, §5), and the mixed form's c·v − t·row then cancels catastrophically.
    const double sjj = S(j, j);
    const double r = std::hypot(sjj, vj);
    const double c = sjj / r;
    const double s = vj / r;
    S(j, j) = r;
    v(j) = 0.0;
    for (Index k = j + 1; k < n; ++k) {
      const double row_k = S(j, k);
      const double v_k = v(k);
      S(j, k) = c * row_k + s * v_k;
      v(k) = c * v_k - s * row_k;
    }
  }
}

FactorStatus downdate_rank1(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v) {
  check_shapes("downdate_rank1", S, v);
  return downdate_rows(S, v, S.rows());
}

FactorStatus update_weighted_rank1(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v,
                                   double weight) {
  check_shapes("update_weighted_rank1", S, v);
  if (!std::isfinite(weight)) return FactorStatus::failure(0);
  if (weight == 0.0) return FactorStatus::success();
  v *= std::sqrt(std::abs(weight));
  if (weight > 0.0) {
    update_rank1(S, v);
    return FactorStatus::success();
  }
  return downdate_rows(S, v, S.rows());
}

FactorStatus downdate_rank1_semidefinite(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> v,
                                         Eigen::Index active_rows) {
  check_shapes("downdate_rank1_semidefinite", S, v);
  const Index n = S.rows();
  if (active_rows < 0 || active_rows > n) {
    throw std::invalid_argument("downdate_rank1_semidefinite: active_rows " + std::to_string(active_rows) +
                                " outside [0, " + std::to_string(n) + "]");
  }
  const double initial_norm = v.norm();
  const FactorStatus status = downdate_rows(S, v, active_rows);
  if (!status.ok) return status;
  // What the active rows could not absorb would need a direction the zero rows do not have.
  const double leftover = v.tail(n - active_rows).norm();
  if (!(leftover <= kSemidefiniteLeftoverRelTol * initial_norm)) return FactorStatus::failure(active_rows);
  return FactorStatus::success();
}

}  // namespace srslam
