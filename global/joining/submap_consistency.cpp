#include "global/joining/submap_consistency.hpp"

#include <algorithm>

#include "common/chi_squared.hpp"
#include "common/so3.hpp"
#include "global/joining/submap_factor.hpp"

namespace srslam {

namespace {

// [R | b] with the feature columns marginalised: the end pose's factor and its offset.
bool pose_only(const Eigen::MatrixXd& R, const Eigen::VectorXd& b, Eigen::Index feature_cols, Eigen::MatrixXd* Rp,
               Eigen::VectorXd* bp) {
  const Eigen::Index n = R.cols();
  Eigen::MatrixXd Rb(R.rows(), n + 1);
  Rb.leftCols(n) = R;
  Rb.col(n) = b.size() == R.rows() ? b : Eigen::VectorXd::Zero(R.rows());
  std::vector<bool> keep(static_cast<size_t>(n + 1), true);
  for (Eigen::Index c = 0; c < feature_cols; ++c) keep[static_cast<size_t>(c)] = false;
  const Eigen::MatrixXd M = marginalise_columns(Rb, keep);
  if (M.cols() != 7) return false;
  const Eigen::Index rows = std::min<Eigen::Index>(M.rows(), 6);
  *Rp = M.topLeftCorner(rows, 6);
  *bp = M.col(6).head(rows);
  return rows > 0;
}

}  // namespace

bool submap_consistency(const Submap& s, const SE3& T_W_B, const SE3& T_W_C_end,
                        const std::map<long, Eigen::Vector3d>* points_world, SubmapConsistency* out) {
  Eigen::VectorXd b;
  Eigen::MatrixXd R = joining_factor(s, true, false, false, &b);  // [features | end pose]
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(s.features.size());
  if (R.rows() == 0 || R.cols() != f + 6) return false;
  bool with_features = points_world != nullptr;
  for (const SubmapFeature& x : s.features) with_features = with_features && points_world->count(x.id) > 0;
  if (!with_features) {
    Eigen::MatrixXd Rp;
    Eigen::VectorXd bp;
    if (!pose_only(R, b, f, &Rp, &bp)) return false;
    R = Rp;
    b = bp;
  }
  // e(s) = e0 + s·e1: the truth scaled by s about the base (the base is exact in its own frame).
  const SE3 T_B_W = T_W_B.inverse();
  const SE3 T_B_C = T_B_W * T_W_C_end;
  const Eigen::Index n = R.cols();
  Eigen::VectorXd e0 = Eigen::VectorXd::Zero(n), e1 = Eigen::VectorXd::Zero(n);
  if (with_features)
    for (size_t k = 0; k < s.features.size(); ++k) {
      const Eigen::Index o = 3 * static_cast<Eigen::Index>(k);
      e0.segment<3>(o) = -s.features[k].position_base;
      e1.segment<3>(o) = T_B_W * points_world->at(s.features[k].id);
    }
  const Eigen::Index p = n - 6;
  e0.segment<3>(p) = -s.end_pose_base.translation();
  e1.segment<3>(p) = T_B_C.translation();
  e0.segment<3>(p + 3) = SO3(s.end_pose_base.rotation().matrix().transpose() * T_B_C.rotation().matrix()).log();
  const Eigen::VectorXd r0 = R * e0 + b, r1 = R * e1;
  const double scale = r1.squaredNorm() > 0 ? -r1.dot(r0) / r1.squaredNorm() : 1.0;
  out->submap = s.id;
  out->chi2 = (r0 + scale * r1).squaredNorm();
  out->dof = static_cast<long>(R.rows()) - 1;
  out->scale = scale;
  out->with_features = with_features;
  out->inside = out->dof > 0 && out->chi2 >= chi_squared_quantile(0.025, static_cast<double>(out->dof)) &&
                out->chi2 <= chi_squared_quantile(0.975, static_cast<double>(out->dof));
  return out->dof > 0;
}

}  // namespace srslam
