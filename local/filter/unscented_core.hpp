#pragma once
// The sigma-point machinery shared by ukf, srukf_dense and srukf. The three differ only in
// how they turn deviations into a covariance or a factor; everything that makes sigma
// points, moves them through the models and weights them is here, once, so that UKF ≡ SRUKF
// is a property of the factor algebra and not of two copies of the models.
#include <Eigen/Core>
#include <vector>

#include "common/camera.hpp"
#include "local/filter/filter.hpp"
#include "local/models/sigma_points.hpp"

namespace srslam {

using RowMatrix12 = Eigen::Matrix<double, Eigen::Dynamic, 12>;

// Camera blocks of the propagated sigma points of the augmented state [x; n]. Only the
// camera moves: the map part of χ±i − x̄ is ±γ S_i,map and is never formed.
struct PropagatedCameras {
  Vector12d center;      // f(x_cam, 0)
  Vector12d mean;        // Σ W χ'_cam
  RowMatrix12 plus, minus;  // one row per row of the augmented factor
};

// camera_and_noise_rows: rows of the augmented factor restricted to the camera (12) and noise
// (6) columns, L_a × 18, L_a = N + 6.
PropagatedCameras propagate_sigma_cameras(const Vector12d& camera_mean, const Eigen::MatrixXd& camera_and_noise_rows,
                                          const SigmaWeights& w, const Eigen::Matrix3d& R_E,
                                          const Eigen::Matrix3d& R_E_next, double dt_s);

// The augmented factor's camera and noise columns, from an upper factor S of the state.
Eigen::MatrixXd augmented_camera_rows(const Eigen::MatrixXd& S, Eigen::Index camera_offset,
                                      const Eigen::Matrix<double, 6, 6>& noise_factor);

// Predicted measurements of every sigma point χ0, χ±i = x ± γ S_iᵀ (i over the rows of S).
struct SigmaProjections {
  Eigen::VectorXd center;        // 2 per target
  Eigen::MatrixXd plus, minus;   // N × 2T
  std::vector<bool> predictable;
};
SigmaProjections project_sigma_points(const PinholeRadTanCamera& camera, const FilterState& state,
                                      const Eigen::MatrixXd& S, double gamma,
                                      const std::vector<MeasurementTarget>& targets);

// Weighted statistics of the measurements over the columns `cols` of a SigmaProjections.
struct MeasurementDeviations {
  Eigen::VectorXd mean;        // ȳ
  Eigen::MatrixXd dev_plus, dev_minus;  // ζ±i − reference (ȳ, or ζ0 in the central form)
  Eigen::VectorXd dev_center;  // ζ0 − ȳ (weighted by w_cov0)
  Eigen::MatrixXd difference;  // ζ+i − ζ−i, for P_xy = γ W Sᵀ D
};
MeasurementDeviations measurement_deviations(const SigmaProjections& p, const std::vector<Eigen::Index>& cols,
                                             const SigmaWeights& w);

// The 2×2 block of P_yy without the pixel noise for one target, Wi·Σ(ζ±i − ref)(ζ±i − ref)ᵀ
// + W0·(ζ0 − ȳ)(ζ0 − ȳ)ᵀ, and its ȳ: what measurement_deviations gives for the target's two
// columns, O(N) and without forming the deviations.
Eigen::Matrix2d target_deviation_covariance(const SigmaProjections& p, size_t target, const SigmaWeights& w,
                                            Eigen::Vector2d* mean);

// Columns (2 per target) of the chosen targets, in order.
std::vector<Eigen::Index> measurement_columns(const std::vector<size_t>& targets);

// The weights of a step: the configured scheme, or its central form (the recovery of
// docs/algorithm.md §6: same γ and W_i, covariance about χ0, semidefinite by construction).
SigmaWeights step_weights(const SigmaScheme& configured, long dimension, bool central);

}  // namespace srslam
