#pragma once
// Submap joining (ARCHITECTURE.md, "The global problems"): one least-squares problem over
// every submap base and every global landmark, in which each closed submap contributes its
// own exported information (ALGORITHM.md §9) as a single whitened residual block. This is
// what turns a set of submaps into one map; the pose graph only supplies the starting point.
//
// Variables. Each base T_W_Bi is a Sim3 in an 8-double block with Sim3Manifold (right
// perturbation, global/sim3_ceres.hpp); each landmark is a world XYZ in a 3-double block,
// keyed by feature id, so the same id in two submaps is one variable.
//
// One submap's residual, e = "estimate minus model", in the record's error ordering
// (common/submap.hpp):
//   e = [X̂_j − T_W_Bi⁻¹·X_j  (j in `features` order) | r̂ − r_h | Log(R_hᵀ·R̂)],
// whitened as R·e with R = sqrt_information. T⁻¹·X is the Sim3 inverse action, scale
// included: the features are in base i's own (monocular, arbitrary) units.
//
// The end pose and the scale. (R̂, r̂) = end_pose_base is the camera at the close, which is
// the next submap's base, so it is compared with T_rel = T_W_Bi⁻¹·T_W_Bnext (next = the
// submap whose previous_id is i). T_rel is a similarity (R_rel, t_rel, s_next/s_i), while the
// filter's end pose is rigid. Its parts mean: t_rel = T_W_Bi⁻¹·(origin of B_next), the next
// origin in base i's units, which is exactly what r̂ measures; R_rel = R_iᵀR_next, which is
// what R̂ measures; and s_next/s_i, the ratio of the two submaps' units, which the filter does
// not observe (its end pose says nothing about the next submap's scale). So r_h = t_rel,
// R_h = R_rel and the relative scale is simply not part of this residual: it is fixed by the
// landmarks the two submaps share (the hand-off features), expressed in both unit systems.
// Note r_h depends on s_i (base i's units) but not on s_next.
//
// No next base (the last submap, or one whose successor started after a lost track): the
// end-pose columns are marginalised out of RᵀR first, and only the feature part is used.
//
// Loops need no terms of their own: a verified loop means two submaps observed the same
// feature ids, and those are one landmark variable here, so every accepted loop edge of the
// pose graph is already implied by the features (and a rejected one cannot bend anything
// beyond what its shared ids say). Which copies of an id are the same landmark is the caller's
// decision: `srslam run` relabels copies that no accepted link ties together
// (global/submap_joiner.hpp), so only verified loops close through the ids.
//
// Gauge: 7 DoF per connected part (submaps linked by an end pose or a shared landmark), held
// by keeping that part's lowest base id (or the chosen one) constant. Monocular scale between
// submaps is then fixed by the shared landmarks, not by a prior.
//
// Determinism: submaps in input order, landmarks in id order, one thread by default, no
// hashed containers where order matters. Numerical trouble is a status, never a throw.
#include <ceres/cost_function.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/sim3.hpp"
#include "common/submap.hpp"
#include "global/solver_options.hpp"

namespace srslam {

enum class BaseFreedom {
  kSim3,         // the real problem: every base but the gauge moves in Sim(3)
  // Rotation and scale of every base held at the initial guess, translations free. Exactly
  // linear when the rotations are exact, which is what the linear oracle test uses.
  kTranslation,
  kConstant,     // structure only: every base held, landmarks refined
};

struct JoiningOptions {
  GlobalSolverOptions solver;  // max_iterations, threads, verbose
  // Tighter than Ceres' defaults for the reason given in Sim3PoseGraphOptions: LM's damping
  // makes the tail of a long chain converge linearly.
  double function_tolerance = 1e-10;
  double parameter_tolerance = 1e-10;
  double gradient_tolerance = 1e-12;
  BaseFreedom base_freedom = BaseFreedom::kSim3;
  // The gauge of the part holding this id; other parts keep their lowest id. Default: lowest.
  std::optional<long> fixed_base;
  // Landmark covariances from ceres::Covariance (sparse QR) at the solution.
  bool compute_landmark_covariances = false;
};

enum class JoiningStatus {
  kConverged,
  kIterationLimit,   // estimates usable, not converged
  kSolverFailure,    // Ceres could not produce a usable solution: initial estimates returned
  kInvalidInput,     // options out of range, or no submap usable; nothing solved
};

const char* to_string(JoiningStatus status);

struct JoiningResult {
  JoiningStatus status = JoiningStatus::kInvalidInput;
  std::string message;
  std::map<long, Sim3> bases;                  // every submap that took part
  std::map<long, Eigen::Vector3d> landmarks;   // every feature id of those submaps
  std::map<long, Eigen::Matrix3d> landmark_covariances;  // when asked for and computable
  bool covariances_computed = false;
  std::vector<long> fixed_base_ids;            // the gauge of each connected part
  // Per submap, |R·e|² at the solution (its residual's dimension is the row count of the
  // factor that was used).
  std::map<long, double> submap_chi2;

  int iterations = 0;        // LM steps after the initial evaluation
  double initial_cost = 0.0; // Ceres cost ½Σ|R·e|²
  double final_cost = 0.0;
  double solve_time_ms = 0.0;  // wall time, problem building included

  long submaps_with_end_pose = 0;  // residual includes the end pose to a next base
  long submaps_marginalised = 0;   // no next base: end pose marginalised out
  long ambiguous_links = 0;        // a second submap naming the same previous_id (ignored link)
  long landmarks_initialised_from_submap = 0;  // no (finite) initial landmark was given
  std::vector<long> skipped_submap_ids;        // no initial base, bad shape or non-finite data
};

// The submaps' ids must be unique; each needs an initial base. Landmarks missing from
// initial_landmarks start at T_W_B·X̂ of the first submap (input order) holding them.
JoiningResult join_submaps(const std::vector<Submap>& submaps, const std::map<long, Sim3>& initial_bases,
                           const std::map<long, Eigen::Vector3d>& initial_landmarks,
                           const JoiningOptions& options = {});

// The feature-only square-root information of a record's factor R over [features | end pose]
// (3m + 6 columns): an upper factor M (rows ≤ 3m) with MᵀM the Schur complement
// Λ_ff − Λ_fp·Λ_pp⁺·Λ_pf of Λ = RᵀR. Computed in square-root form, never forming Λ: a
// column-pivoted QR of the pose columns, Q = [Q₁ Q₂] with Q₁ spanning them, leaves Q₂ᵀ·R_f,
// whose Gram matrix is that complement (min over δp of |R_p·δp + R_f·δf|² = |Q₂ᵀR_f·δf|²), then a
// QR makes it upper. A singular pose block (rank < 6) is handled by the pivoting. Returns an
// empty matrix for a wrong shape or non-finite input.
Eigen::MatrixXd marginalise_end_pose(const Eigen::MatrixXd& sqrt_information, long num_features);

// The residual of one submap as a Ceres cost (exposed for the Jacobian tests). Parameter
// blocks in order: base i (8), the next base (8, only when with_next), then one landmark (3)
// per feature in `features` order. sqrt_information has 3m + 6 columns with a next base, 3m
// without. Jacobians are analytic in the tangent and handed over in ambient form
// (J_tangent·MinusJacobian), exact because the residual ignores the quaternion's norm.
ceres::CostFunction* make_submap_joining_cost(const Submap& submap, const Eigen::MatrixXd& sqrt_information,
                                              bool with_next);

}  // namespace srslam
