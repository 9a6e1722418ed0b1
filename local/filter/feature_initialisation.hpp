#pragma once
// Undelayed inverse-depth initialisation of k features at once (docs/algorithm.md §5; Montiel,
// Civera and Davison 2006; Holmes, Klein and Murray 2008 §IV-B), in the form of each filter.
//
// The pdf [x; y(2k); ρ0(k)] with factor blkdiag(S, σ_px I, σ_ρ I) goes through g, which is the
// identity on x and appends per feature [θ, φ, ρ, T_FO]: θ, φ of the undistorted pixel ray
// rotated into the map frame by R = R_E·Exp(δφ), ρ = ρ0 and T_FO = r, an exact copy of the
// camera position. The result has rank N + 3k in N + 6k dimensions; the three forms give the
// same canonical factor (a zero pivot is an exactly zero row), which UKF ≡ SRUKF needs.
//
// Every function is transactional: on failure the state and covariance are untouched.
#include <Eigen/Core>
#include <vector>

#include "common/camera.hpp"
#include "local/models/feature_status.hpp"
#include "local/filter/filter.hpp"
#include "local/models/sigma_points.hpp"

namespace srslam {

struct InverseDepthInitOptions {
  double rho_initial = 1.0;     // 1/m, Civera et al.: the 95 % region reaches infinity
  double sigma_rho = 1.0;       // 1/m
  double sigma_pixel_px = 1.0;  // the filter's pixel noise
  SigmaScheme sigma_scheme;     // unscented forms only, with L = N + 3k
  bool central_form = false;    // the recovery form of docs/algorithm.md §6 (no W0 term)
};

// The options a filter configured with `filter` uses (its pixel noise and sigma scheme).
InverseDepthInitOptions inverse_depth_init_options(const FilterOptions& filter);

// The weights of an initialisation of k features into a state of dimension N: L = N + 3k.
SigmaWeights initialisation_weights(const InverseDepthInitOptions& options, Eigen::Index state_dim, size_t k);

// SRUKF. S is the upper factor of the state (N × N). O(N·k²) flops: the pairing of §3 makes the
// old columns of the new factor S itself, only the 3k non-linear columns are QR-factored, and
// the re-ordering re-triangularises the (12 + 6k) trailing columns only. Copying S into the
// larger matrix is O(N²) memory traffic, no arithmetic.
FeatureStatus add_inverse_depth_features_srukf(const PinholeRadTanCamera& camera,
                                               const InverseDepthInitOptions& options,
                                               const std::vector<NewFeature>& features, FilterState* state,
                                               Eigen::MatrixXd* S);

// UKF. P is the dense covariance (both triangles), S its upper factor, which the UKF keeps for
// its sigma points. The covariance of the unscented transform is formed densely; the new S is
// its semidefinite Cholesky factor (a plain LLT meets the 3k zero pivots of T_FO ≡ r).
FeatureStatus add_inverse_depth_features_ukf(const PinholeRadTanCamera& camera, const InverseDepthInitOptions& options,
                                             const std::vector<NewFeature>& features, FilterState* state,
                                             Eigen::MatrixXd* P, Eigen::MatrixXd* S);

// EKF. P' = J blkdiag(P, σ_px² I, σ_ρ² I) Jᵀ with the analytic Jacobian of g (undistortion
// and rotation included). Reads the lower triangle of P only; writes both triangles.
FeatureStatus add_inverse_depth_features_ekf(const PinholeRadTanCamera& camera, const InverseDepthInitOptions& options,
                                             const std::vector<NewFeature>& features, FilterState* state,
                                             Eigen::MatrixXd* P);

// The first half of the SRUKF form, for tests and benchmarks: mean and upper factor in the
// order [x | (θ, φ, ρ)_1 … (θ, φ, ρ)_k | T_FO,1 … T_FO,k], after the W0 term. Its trailing 3k
// rows are exactly zero.
struct TfoLastExtension {
  Eigen::VectorXd mean;
  Eigen::MatrixXd factor;
};
FeatureStatus extend_factor_tfo_last(const PinholeRadTanCamera& camera, const InverseDepthInitOptions& options,
                                     const std::vector<NewFeature>& features, const FilterState& state,
                                     const Eigen::MatrixXd& S, TfoLastExtension* out);

// Azimuth and elevation (the inverse of inverse_depth_ray) of a map-frame direction.
Eigen::Vector2d ray_azimuth_elevation(const Eigen::Vector3d& ray);

}  // namespace srslam
