#include "global/joining/submap_factor.hpp"

#include <algorithm>

#include <Eigen/Householder>
#include <Eigen/QR>

namespace srslam {
namespace {

// Rows ≤ columns, upper: a QR of C keeps CᵀC and drops rows that can only be zero.
Eigen::MatrixXd upper_factor(const Eigen::MatrixXd& C) {
  if (C.rows() == 0 || C.cols() == 0) return Eigen::MatrixXd(0, C.cols());
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(C);
  const Eigen::Index r = std::min(C.rows(), C.cols());
  return qr.matrixQR().topRows(r).triangularView<Eigen::Upper>();
}

}  // namespace

Eigen::MatrixXd marginalise_columns(const Eigen::MatrixXd& R, const std::vector<bool>& keep) {
  if (static_cast<Eigen::Index>(keep.size()) != R.cols() || !R.allFinite()) return Eigen::MatrixXd();
  std::vector<Eigen::Index> kept, gone;
  for (Eigen::Index c = 0; c < R.cols(); ++c) (keep[static_cast<std::size_t>(c)] ? kept : gone).push_back(c);
  const Eigen::Index nk = static_cast<Eigen::Index>(kept.size()), ng = static_cast<Eigen::Index>(gone.size());
  if (R.rows() == 0 || nk == 0) return Eigen::MatrixXd(0, nk);
  Eigen::MatrixXd B(R.rows(), nk), G(R.rows(), ng);
  for (Eigen::Index j = 0; j < nk; ++j) B.col(j) = R.col(kept[static_cast<std::size_t>(j)]);
  if (ng == 0) return R;  // nothing to marginalise: the record's factor as it is
  for (Eigen::Index j = 0; j < ng; ++j) G.col(j) = R.col(gone[static_cast<std::size_t>(j)]);
  // The pivoted QR decides the marginalised block's rank: for a singular one the complement uses
  // the pseudo-inverse, i.e. only the directions that carry information absorb anything.
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(G);
  const Eigen::Index k = qr.rank();
  B.applyOnTheLeft(qr.householderQ().transpose());
  return upper_factor(B.bottomRows(R.rows() - k));
}

Eigen::MatrixXd marginalise_end_pose(const Eigen::MatrixXd& sqrt_information, long num_features) {
  const Eigen::MatrixXd& R = sqrt_information;
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(num_features);
  if (num_features < 0 || R.cols() != f + 6 || !R.allFinite()) return Eigen::MatrixXd();
  std::vector<bool> keep(static_cast<std::size_t>(f + 6), true);
  for (Eigen::Index c = f; c < f + 6; ++c) keep[static_cast<std::size_t>(c)] = false;
  return marginalise_columns(R, keep);
}

Eigen::MatrixXd joining_factor(const Submap& s, bool with_next, bool end_link, bool start_link,
                               Eigen::VectorXd* offset) {
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(s.features.size());
  const Eigen::Index n = s.exported_columns();
  if (offset != nullptr) *offset = Eigen::VectorXd();
  if (s.sqrt_information.cols() != n) return Eigen::MatrixXd();
  // The offset rides along as one more kept column: marginalising [R | b] transforms both alike.
  Eigen::MatrixXd Rb(s.sqrt_information.rows(), n + 1);
  Rb.leftCols(n) = s.sqrt_information;
  Rb.col(n).setZero();
  if (s.sqrt_information_offset.size() == s.sqrt_information.rows()) Rb.col(n) = s.sqrt_information_offset;
  std::vector<bool> keep(static_cast<std::size_t>(n + 1), true);
  const auto drop = [&](Eigen::Index from, Eigen::Index count) {
    for (Eigen::Index c = from; c < from + count; ++c) keep[static_cast<std::size_t>(c)] = false;
  };
  Eigen::Index c = f;
  if (!with_next) drop(c, 6);
  c += 6;
  if (s.exports_end_velocity) {
    if (!(with_next && end_link)) drop(c, 6);
    c += 6;
  }
  if (s.exports_start_velocity && !start_link) drop(c, 6);
  const Eigen::MatrixXd M = marginalise_columns(Rb, keep);
  if (M.cols() == 0) return Eigen::MatrixXd();
  const Eigen::Index kept = M.cols() - 1;
  // A row past the kept columns holds only the offset: a constant of the cost, dropped.
  const Eigen::Index rows = std::min(M.rows(), kept);
  if (offset != nullptr) *offset = M.col(kept).head(rows);
  return M.topLeftCorner(rows, kept);
}

}  // namespace srslam
