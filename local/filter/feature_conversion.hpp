#pragma once
// Inverse depth → XYZ conversion (docs/algorithm.md §5; Civera, Davison and Montiel 2008). An
// inverse-depth entry [θ, φ, ρ, T_FO] (6) becomes the point X = T_FO + m(θ, φ)/ρ (3) once its
// depth is well enough known that the Euclidean form is as linear as the inverse-depth one:
// the linearity index below falls under a threshold (0.1 by default). The entry keeps its id
// and its place in the layout; every later offset shifts by −3.
//
// Three forms, one per filter:
//   factor (SRUKF): a square-root unscented transform on S, O(N²), canonical result;
//   ukf:            the same unscented transform on the dense P, then S = chol_semidefinite(P);
//   ekf:            P' = A P Aᵀ with the analytic Jacobian of X.
// The unscented forms use the sigma points of the whole state, χ±i = x ± γ S_iᵀ over all N rows
// of S, with L = N: the conversion is the unscented transform of the map g(x) that is the
// identity on every other state and X(entry) on the entry. That is the same choice the other
// steps make (a step's L is the dimension of what its sigma points span), and it is what makes
// factor ≡ ukf exact: a 6-point scheme over chol(P_ee) would give a different (equally valid)
// transform for the non-linear X, and the two filters would drift apart.
//
// Every function is transactional: on failure the state and the covariance are untouched.
// Nothing asserts or throws on bad input; it is reported as FeatureStatus::Code::bad_input.
#include <Eigen/Core>

#include "local/models/feature_status.hpp"
#include "local/filter/filter.hpp"
#include "local/models/sigma_points.hpp"

namespace srslam {

using Vector6d = Eigen::Matrix<double, 6, 1>;

struct ConversionOptions {
  double linearity_threshold = 0.1;  // Civera et al.'s L_d below which the entry converts
  SigmaScheme sigma_scheme;          // unscented forms only, with L = N (the state dimension)
  bool central_form = false;         // the recovery form of docs/algorithm.md §6 (no W0 term)
};

// The options a filter configured with `filter` uses.
ConversionOptions conversion_options(const FilterOptions& filter);

// Civera, Davison, Montiel 2008, eq. (for the depth coordinate along the ray):
//   L_d = 4 σ_d / d · |cos α|,  σ_d = σ_ρ / ρ²,
// d = ‖X − r‖ the distance (m) from the current camera position r to the point X = T_FO + m/ρ,
// α the angle between the anchor ray m(θ, φ) and X − r. σ_ρ in 1/m, ρ in 1/m, so σ_d and d are
// in metres and L_d is dimensionless. A point seen from its anchor (no baseline) has cos α = 1
// and L_d = 4σ_ρ/ρ: the depth is as uncertain as at initialisation. The wider the baseline
// (cos α → 0) and the better ρ is known, the smaller L_d.
// entry: [θ (rad), φ (rad), ρ (1/m), T_FO (m)]; sigma_rho: √P_ρρ. Returns +∞ where the index is
// undefined (ρ ≤ 0: point at or beyond infinity, camera on the point, non-finite input): such an
// entry is never converted.
double linearity_index(const Vector6d& entry, double sigma_rho, const Eigen::Vector3d& camera_position);

// The same for entry `entry_index` of state.layout, with covariance_block_of_entry_6x6 its 6×6
// marginal covariance (only P_ρρ = (2, 2) is read). Returns +∞ for an XYZ entry, an index out of
// range, a block that is not 6×6 or a negative variance.
double linearity_index(const FilterState& state, size_t entry_index,
                       const Eigen::Ref<const Eigen::MatrixXd>& covariance_block_of_entry_6x6);

// true when entry `entry_index` is inverse depth and its linearity index is below the threshold.
bool needs_conversion(const FilterState& state, size_t entry_index,
                      const Eigen::Ref<const Eigen::MatrixXd>& covariance_block_of_entry_6x6,
                      const ConversionOptions& options = ConversionOptions());

// The 6×6 marginal of the entry at `offset` from an upper factor: rows [0, offset + 6) of its
// columns, O(offset) (the rows below are zero there).
Eigen::Matrix<double, 6, 6> entry_covariance_from_factor(const Eigen::MatrixXd& S, Eigen::Index offset);

// SRUKF. S is the upper factor of the state (N × N). Only the 6 entry columns are transformed:
// each row i of S gives the pair f(e ± γ S_i,e); paired as in docs/algorithm.md §3 its difference
// row replaces the 6 columns by 3 and keeps S_i elsewhere exactly (√(2W_i)·γ = 1), its sum row
// lives in the 3 new columns only. The rows before the entry stay upper triangular (their pivots
// are in earlier columns); the entry's 6 rows and the sum rows are folded into the trailing
// block by Givens rotations (update_rank1), the W0 term is a weighted rank-one update or
// downdate there, and the block is made canonical. O(N²) flops.
FeatureStatus convert_to_xyz_factor(long id, const ConversionOptions& options, FilterState* state,
                                    Eigen::MatrixXd* S);

// UKF. P is the dense covariance (both triangles), S its upper factor (the UKF's sigma points).
// P' is formed densely: the other states' block is P's, the cross-covariance is
// γ W_i Σ_i (f⁺_i − f⁻_i) S_iᵀ, the point's block the weighted outer products. S' is its
// semidefinite Cholesky factor. O(N²) for P', O(N³) for the factor (the UKF's usual price).
FeatureStatus convert_to_xyz_ukf(long id, const ConversionOptions& options, FilterState* state, Eigen::MatrixXd* P,
                                 Eigen::MatrixXd* S);

// EKF. X is linearised at the mean: J = [∂m/∂(θ,φ)/ρ, −m/ρ², I₃]. Reads the lower triangle of P
// only; writes both triangles.
FeatureStatus convert_to_xyz_ekf(long id, FilterState* state, Eigen::MatrixXd* P);

// The Euclidean point of an inverse-depth entry and, optionally, its 3×6 Jacobian.
Eigen::Vector3d inverse_depth_to_xyz(const Vector6d& entry, Eigen::Matrix<double, 3, 6>* J = nullptr);

}  // namespace srslam
