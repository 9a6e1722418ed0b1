#pragma once
// The weights of the pose graph's edges: what a submap's own export says about its end pose
// (odometry), and what a loop's RANSAC refit left over (loops). Both end as a 7×7 square-root
// information L in the pose graph's residual tangent [ρ; φ; σ] (global/graph/sim3_pose_graph.hpp),
// LᵀL the information, L upper triangular.
//
// Numerical trouble is reported in counters, never thrown: a degenerate submap still gets an
// edge (regularised and counted), because a run never dies of one bad submap.
#include <Eigen/Core>

#include "common/se3.hpp"
#include "common/sim3.hpp"
#include "common/submap.hpp"
#include "global/loops/sim3_ransac.hpp"

namespace srslam {

struct MarginalisationReport {
  bool valid = false;     // sqrt_information had the record's shape (3·features + 6 columns)
  bool shortcut = false;  // upper factor with an invertible feature block: read off its corner
  bool degenerate = false;  // the feature block was singular; it was regularised
};

// The 6×6 information of the end-pose error [δr; δφ] (the record's convention) with the
// features marginalised out: the Schur complement Λ_pp − Λ_pf·Λ_ff⁻¹·Λ_fp of Λ = RᵀR.
// When R is upper triangular with a non-singular feature block, that complement is exactly
// R₂₂ᵀR₂₂ (its trailing rows and columns), no products needed. Otherwise Λ_ff is factored and,
// when singular to working precision, `relative_regularisation`·max diag(Λ_ff) is added to its
// diagonal. That is harmless in the null directions: for a semidefinite Λ, a direction with
// no information on the features has no cross term with the pose either. Returns zero when
// the shape is wrong (report->valid false).
Matrix6d marginal_end_pose_information(const Eigen::MatrixXd& sqrt_information, long num_features,
                                       double relative_regularisation, MarginalisationReport* report);

// Upper S with SᵀS = A for a symmetric A that should be positive definite. When the plain
// factorisation fails or leaves a pivot below 1e-15 of the largest diagonal, a diagonal
// jitter is added, growing 100× a round from 1e-10 of the largest diagonal. Returns the
// jitter rounds used (0 when none were needed), or −1 when even the largest failed (S is
// then left as the identity).
int robust_upper_cholesky(const Matrix7d& A, Matrix7d* S);

struct OdometryWeighting {
  // The log-scale row is a configured prior: the record carries no scale information (its
  // error vector is 6-DoF), and the depth uncertainty of the inherited features is not
  // exported either. 0.02 reads as about 2 % scale drift per submap.
  double log_scale_sigma = 0.02;
  double relative_regularisation = 1e-9;  // for a singular feature block, see above
  // true: the end pose's information as the submap's filter has it (Submap::
  // end_pose_sqrt_information, the inherited prior included); false: the Schur complement of
  // the export, which has the inherited prior subtracted. The pose graph has no landmarks, so
  // an edge from the export has lost what the submap knew through the features it was handed,
  // whose information the export leaves to the previous submap's features, which the graph
  // marginalises away too: that edge is weaker than the submap's own estimate (measured:
  // docs/findings.md). The price: consecutive edges then share what one
  // submap handed to the next, which the graph treats as independent, so it is somewhat
  // over-confident (and its loop χ² gate with it). Falls back to the export when the record
  // has none.
  bool from_filter_end_pose = true;
  // Used when the record's sqrt_information is unusable (wrong shape, not finite).
  double fallback_sigma_position_m = 0.1;
  double fallback_sigma_rotation_rad = 0.05;
};

struct OdometryInformation {
  Matrix7d sqrt_information = Matrix7d::Identity();
  MarginalisationReport marginalisation;
  int jitter_rounds = 0;  // of robust_upper_cholesky; −1 means the fallback was used instead
  bool fallback = false;  // the configured sigmas were used instead of the record
};

// The odometry edge base → next base of one submap, measurement Z = Sim3(end_pose_base, 1).
// The record's error e = [δr; δφ] (additive position in the base frame, rotation on the
// right) and the graph's residual tangent ξ = [ρ; φ] of Log(Z⁻¹·T_i⁻¹·T_j) are related to
// first order by δr = R_Z·ρ, δφ = φ, so Λ_ξ = JᵀΛ_eJ with J = blkdiag(R_Z, I). The σ row is
// the configured prior, uncorrelated with the rest.
OdometryInformation odometry_sqrt_information(const Submap& submap, const OdometryWeighting& weighting);

struct LoopWeighting {
  // Added to the covariance of the refit as a floor for what residuals cannot reveal: each
  // submap's features share an error relative to its own base (the base is exact, the
  // features are not), which moves all of them together and so looks like a perfect fit.
  // In the tangent of T_old_new: ρ in the new base's units, φ in rad, σ in log units.
  double sigma_position_m = 0.02;
  double sigma_rotation_rad = 0.005;
  double sigma_log_scale = 0.005;
  // Below this the per-point sigma estimated from the refit residuals is not trusted (few
  // inliers can fit their own noise).
  double min_point_sigma_m = 0.005;
};

struct LoopInformation {
  Matrix7d sqrt_information = Matrix7d::Identity();
  double point_sigma_m = 0.0;  // per-axis point noise estimated from the refit residuals
  int jitter_rounds = 0;
};

// The information of the loop measurement Z = fit.T_A_B (old base A, new base B) from the
// refit: with e_k = p_A,k − Z·Exp(δ)·p_B,k over the inliers, Cov(δ) ≈ σ̂²·(Σ J_kᵀJ_k)⁻¹ where
// σ̂² = SSE/(3n − 7), then the configured floor is added. Since the graph's residual is
// Log(Z⁻¹·T_A⁻¹·T_B), which is δ to first order, this is the information it needs.
LoopInformation loop_sqrt_information(const Eigen::Matrix3Xd& points_a, const Eigen::Matrix3Xd& points_b,
                                      const Sim3RansacResult& fit, const LoopWeighting& weighting);

}  // namespace srslam
