#include "global/mapper/edge_information.hpp"

#include "global/joining/submap_factor.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

namespace srslam {
namespace {

// A pivot this far below the largest diagonal carries no information a double can trust.
constexpr double kRelativePivotFloor = 1e-15;

// R is upper triangular in its stored column order (exact zeros below the diagonal, which is
// what a factorisation that stores an upper factor leaves).
bool is_upper_triangular(const Eigen::MatrixXd& R) {
  for (Eigen::Index j = 0; j < R.cols(); ++j)
    for (Eigen::Index i = j + 1; i < R.rows(); ++i)
      if (R(i, j) != 0.0) return false;
  return true;
}

// The leading f×f block of an upper R is invertible, with no diagonal below 1e-9 of the
// largest: then the trailing corner is the Schur complement without loss of precision.
bool leading_block_invertible(const Eigen::MatrixXd& R, Eigen::Index f) {
  if (R.rows() < f) return false;
  double largest = 0.0, smallest = f > 0 ? std::abs(R(0, 0)) : 0.0;
  for (Eigen::Index i = 0; i < f; ++i) {
    largest = std::max(largest, std::abs(R(i, i)));
    smallest = std::min(smallest, std::abs(R(i, i)));
  }
  return f == 0 || smallest > 1e-9 * largest;
}

bool pivots_fine(const Eigen::MatrixXd& L, double largest_diagonal) {
  for (Eigen::Index i = 0; i < L.rows(); ++i)
    if (!(L(i, i) * L(i, i) > kRelativePivotFloor * largest_diagonal)) return false;
  return true;
}

Matrix6d symmetrised(const Matrix6d& A) { return 0.5 * (A + A.transpose()); }

}  // namespace

Matrix6d marginal_end_pose_information(const Eigen::MatrixXd& sqrt_information, long num_features,
                                       double relative_regularisation, MarginalisationReport* report) {
  MarginalisationReport local;
  MarginalisationReport& rep = report != nullptr ? *report : local;
  rep = MarginalisationReport{};
  const Eigen::MatrixXd& R = sqrt_information;
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(num_features);
  if (num_features < 0 || R.cols() != f + 6 || R.rows() == 0 || !R.allFinite()) return Matrix6d::Zero();
  rep.valid = true;

  if (is_upper_triangular(R) && leading_block_invertible(R, f)) {
    rep.shortcut = true;
    const Eigen::MatrixXd corner = R.bottomRightCorner(R.rows() - f, 6);
    return symmetrised(corner.transpose() * corner);
  }

  const Eigen::MatrixXd A_f = R.leftCols(f);
  const Eigen::MatrixXd A_p = R.rightCols(6);
  const Matrix6d lambda_pp = A_p.transpose() * A_p;
  if (f == 0) return symmetrised(lambda_pp);
  Eigen::MatrixXd lambda_ff = A_f.transpose() * A_f;
  const Eigen::MatrixXd lambda_fp = A_f.transpose() * A_p;
  const double largest = std::max(lambda_ff.diagonal().maxCoeff(), 1e-300);

  Eigen::LLT<Eigen::MatrixXd> llt(lambda_ff);
  if (llt.info() != Eigen::Success || !pivots_fine(llt.matrixL(), largest)) {
    rep.degenerate = true;
    lambda_ff.diagonal().array() += std::max(relative_regularisation, kRelativePivotFloor) * largest;
    llt.compute(lambda_ff);
    // Λ_ff is a Gram matrix plus a positive diagonal: this cannot fail short of non-finite
    // input, which was refused above. Guard anyway and keep only the pose block's own part.
    if (llt.info() != Eigen::Success) return symmetrised(lambda_pp);
  }
  // Λ_pf·Λ_ff⁻¹·Λ_fp = WᵀW with W = L⁻¹·Λ_fp: one triangular solve, symmetric by construction.
  const Eigen::MatrixXd W = llt.matrixL().solve(lambda_fp);
  return symmetrised(lambda_pp - W.transpose() * W);
}

int robust_upper_cholesky(const Matrix7d& A, Matrix7d* S) {
  *S = Matrix7d::Identity();
  if (!A.allFinite()) return -1;
  const Matrix7d sym = 0.5 * (A + A.transpose());
  const double largest = sym.diagonal().maxCoeff();
  if (!(largest > 0.0)) return -1;
  constexpr int kRounds = 6;  // jitter 1e-10 … 1e0 of the largest diagonal
  for (int round = 0; round <= kRounds; ++round) {
    const double jitter = round == 0 ? 0.0 : 1e-10 * std::pow(100.0, round - 1) * largest;
    Matrix7d M = sym;
    M.diagonal().array() += jitter;
    const Eigen::LLT<Matrix7d> llt(M);
    if (llt.info() == Eigen::Success) {
      const Matrix7d L = llt.matrixL();
      bool fine = true;
      for (int i = 0; i < 7; ++i) fine = fine && L(i, i) * L(i, i) > kRelativePivotFloor * largest;
      if (fine && L.allFinite()) {
        *S = L.transpose();
        return round;
      }
    }
  }
  return -1;
}

OdometryInformation odometry_sqrt_information(const Submap& submap, const OdometryWeighting& weighting) {
  OdometryInformation out;
  const Eigen::MatrixXd& S = submap.end_pose_sqrt_information;
  Matrix6d lambda_e;
  if (weighting.from_filter_end_pose && S.rows() == 6 && S.cols() == 6 && S.allFinite()) {
    lambda_e = S.transpose() * S;
    out.marginalisation.valid = true;
    out.marginalisation.shortcut = true;
  } else {
    // The record's hand-off velocities (if exported) are marginalised first: [features | pose].
    lambda_e = marginal_end_pose_information(joining_factor(submap, true, false, false),
                                             static_cast<long>(submap.features.size()),
                                             weighting.relative_regularisation, &out.marginalisation);
  }

  Matrix7d lambda = Matrix7d::Zero();
  if (out.marginalisation.valid) {
    Matrix6d J = Matrix6d::Identity();
    J.topLeftCorner<3, 3>() = submap.end_pose_base.rotation().matrix();
    lambda.topLeftCorner<6, 6>() = J.transpose() * lambda_e * J;
  }
  lambda(6, 6) = 1.0 / (weighting.log_scale_sigma * weighting.log_scale_sigma);
  out.jitter_rounds = out.marginalisation.valid ? robust_upper_cholesky(lambda, &out.sqrt_information) : -1;

  if (out.jitter_rounds < 0) {
    // The configured sigmas, the same in every direction, so the rotation into ρ is moot.
    out.fallback = true;
    Vector7d sigma;
    const double p = weighting.fallback_sigma_position_m, r = weighting.fallback_sigma_rotation_rad;
    sigma << p, p, p, r, r, r, weighting.log_scale_sigma;
    out.sqrt_information = sigma.cwiseInverse().asDiagonal();
  }
  return out;
}

LoopInformation loop_sqrt_information(const Eigen::Matrix3Xd& points_a, const Eigen::Matrix3Xd& points_b,
                                      const Sim3RansacResult& fit, const LoopWeighting& weighting) {
  LoopInformation out;
  Matrix7d H = Matrix7d::Zero();
  double sse = 0.0;
  for (const int k : fit.inliers) {
    Matrix37d J;
    const Eigen::Vector3d predicted = fit.T_A_B.act(points_b.col(k), nullptr, &J);
    sse += (points_a.col(k) - predicted).squaredNorm();
    H += J.transpose() * J;
  }
  const long n = static_cast<long>(fit.inliers.size());
  const long dof = 3 * n - 7;
  const double sigma2_fit = dof > 0 ? sse / static_cast<double>(dof) : 0.0;
  const double sigma2 = std::max(sigma2_fit, weighting.min_point_sigma_m * weighting.min_point_sigma_m);
  out.point_sigma_m = std::sqrt(sigma2);

  // Cov(δ) = σ̂²·H⁻¹, through the same robust factor: H is singular only for degenerate
  // (collinear) inlier sets, which RANSAC's plane test keeps out, but a jittered H merely
  // leaves the floor to bound that direction.
  Matrix7d H_upper;
  Matrix7d covariance = Matrix7d::Zero();
  if (robust_upper_cholesky(H, &H_upper) >= 0) {
    const Matrix7d H_upper_inv = H_upper.triangularView<Eigen::Upper>().solve(Matrix7d::Identity());
    covariance = sigma2 * H_upper_inv * H_upper_inv.transpose();  // (UᵀU)⁻¹ = U⁻¹U⁻ᵀ
  }
  Vector7d floor;
  const double p = weighting.sigma_position_m, r = weighting.sigma_rotation_rad;
  floor << p, p, p, r, r, r, weighting.sigma_log_scale;
  covariance.diagonal() += floor.cwiseProduct(floor);
  covariance = 0.5 * (covariance + covariance.transpose());

  // Information = Cov⁻¹ from the covariance's own factor, then its upper factor.
  const Eigen::LLT<Matrix7d> llt(covariance);
  const Matrix7d information = llt.solve(Matrix7d::Identity());
  out.jitter_rounds = robust_upper_cholesky(0.5 * (information + information.transpose()), &out.sqrt_information);
  if (out.jitter_rounds < 0) out.sqrt_information = floor.cwiseInverse().asDiagonal();
  return out;
}

}  // namespace srslam
