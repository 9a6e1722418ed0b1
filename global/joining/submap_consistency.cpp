#include "global/joining/submap_consistency.hpp"

#include <algorithm>

#include "common/chi_squared.hpp"
#include "common/so3.hpp"
#include "global/joining/submap_factor.hpp"

namespace srslam {

namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

// [R | b] with the first feature_cols columns marginalised: the factor of the rest and its offset.
bool without_features(const Eigen::MatrixXd& R, const Eigen::VectorXd& b, Eigen::Index feature_cols,
                      Eigen::MatrixXd* Rp, Eigen::VectorXd* bp) {
  const Eigen::Index n = R.cols(), kept = n - feature_cols;
  Eigen::MatrixXd Rb(R.rows(), n + 1);
  Rb.leftCols(n) = R;
  Rb.col(n) = b.size() == R.rows() ? b : Eigen::VectorXd::Zero(R.rows());
  std::vector<bool> keep(static_cast<size_t>(n + 1), true);
  for (Eigen::Index c = 0; c < feature_cols; ++c) keep[static_cast<size_t>(c)] = false;
  const Eigen::MatrixXd M = marginalise_columns(Rb, keep);
  if (M.cols() != kept + 1) return false;
  const Eigen::Index rows = std::min<Eigen::Index>(M.rows(), kept);
  *Rp = M.topLeftCorner(rows, kept);
  *bp = M.col(kept).head(rows);
  return rows > 0;
}

// The rows of one exported velocity: v scales with the map, ω does not.
void velocity_errors(const Vector6d& estimate, const Vector6d& truth, Eigen::Index at, Eigen::VectorXd* e0,
                     Eigen::VectorXd* e1) {
  e0->segment<3>(at) = -estimate.head<3>();
  e1->segment<3>(at) = truth.head<3>();
  e0->segment<3>(at + 3) = truth.tail<3>() - estimate.tail<3>();
}

}  // namespace

bool submap_consistency(const Submap& s, const SubmapTruth& truth, SubmapConsistency* out) {
  const bool end_link = s.exports_end_velocity && truth.end_velocity.has_value();
  const bool start_link = s.exports_start_velocity && truth.start_velocity.has_value();
  Eigen::VectorXd b;
  Eigen::MatrixXd R = joining_factor(s, true, end_link, start_link, &b);  // [features | end pose | velocities]
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(s.features.size());
  const Eigen::Index rest = 6 + (end_link ? 6 : 0) + (start_link ? 6 : 0);
  if (R.rows() == 0 || R.cols() != f + rest) return false;
  const std::map<long, Eigen::Vector3d>* points = truth.points_world;
  bool with_features = points != nullptr;
  for (const SubmapFeature& x : s.features) with_features = with_features && points->count(x.id) > 0;
  if (!with_features) {
    Eigen::MatrixXd Rp;
    Eigen::VectorXd bp;
    if (!without_features(R, b, f, &Rp, &bp)) return false;
    R = Rp;
    b = bp;
  }
  // e(s) = e0 + s·e1: the truth scaled by s about the base (the base is exact in its own frame).
  const SE3 T_B_W = truth.T_W_B.inverse();
  const SE3 T_B_C = T_B_W * truth.T_W_C_end;
  const Eigen::Index n = R.cols();
  Eigen::VectorXd e0 = Eigen::VectorXd::Zero(n), e1 = Eigen::VectorXd::Zero(n);
  if (with_features)
    for (size_t k = 0; k < s.features.size(); ++k) {
      const Eigen::Index o = 3 * static_cast<Eigen::Index>(k);
      e0.segment<3>(o) = -s.features[k].position_base;
      e1.segment<3>(o) = T_B_W * points->at(s.features[k].id);
    }
  Eigen::Index p = n - rest;
  e0.segment<3>(p) = -s.end_pose_base.translation();
  e1.segment<3>(p) = T_B_C.translation();
  e0.segment<3>(p + 3) = SO3(s.end_pose_base.rotation().matrix().transpose() * T_B_C.rotation().matrix()).log();
  p += 6;
  if (end_link) {
    velocity_errors(s.end_velocity, *truth.end_velocity, p, &e0, &e1);
    p += 6;
  }
  if (start_link) velocity_errors(s.start_velocity, *truth.start_velocity, p, &e0, &e1);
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
