#pragma once
// Submap joining (ARCHITECTURE.md, "The global problems"): one least-squares problem over
// every submap base and every global landmark, in which each closed submap contributes its
// own exported information (ALGORITHM.md §9) as a single whitened residual block. This is
// what turns a set of submaps into one map; the pose graph only supplies the starting point.
//
// Variables. Each base T_W_Bi is a Sim3 in an 8-double block with Sim3Manifold (right
// perturbation, global/graph/sim3_ceres.hpp); each landmark is a world XYZ in a 3-double block,
// keyed by feature id, so the same id in two submaps is one variable.
//
// One submap's residual, e = "estimate minus model", in the record's error ordering
// (common/submap.hpp):
//   e = [X̂_j − T_W_Bi⁻¹·X_j  (j in `features` order) | r̂ − r_h | Log(R_hᵀ·R̂)],
// whitened as R·e + b with R = sqrt_information and b = sqrt_information_offset (the
// likelihood's mean, common/submap.hpp). T⁻¹·X is the Sim3 inverse action, scale
// included: the features are in base i's own (monocular, arbitrary) units.
//
// The end pose and the scale. (R̂, r̂) = end_pose_base is the camera at the close, which is
// the next submap's base, so it is compared with T_rel = T_W_Bi⁻¹·T_W_Bnext (next = the
// submap whose previous_id is i). T_rel is a similarity (R_rel, t_rel, s_next/s_i), while the
// filter's end pose is rigid. Its parts mean: t_rel = T_W_Bi⁻¹·(origin of B_next), the next
// origin in base i's units, which is exactly what r̂ measures; R_rel = R_iᵀR_next, which is
// what R̂ measures; and s_next/s_i, the ratio of the two submaps' units, which the filter does
// not observe (its end pose says nothing about the next submap's scale). So r_h = t_rel,
// R_h = R_rel, and the relative scale is not measured by the end pose but known: the hand-off
// is a rigid change of frame, so the next submap works in this one's units and s_next/s_i = 1.
// One more row holds it, log(s_i/s_next)/σ with σ = handoff_log_scale_sigma (tiny for one
// filter's exact information; by default the pose graph's scale drift, see JoiningOptions). Leaving
// it free (format 2) let the join spend the shared landmarks on a scale the single filter never
// had (tests/test_joining_matches_single_filter.cpp: with the row, the end camera's covariance
// went from e^0.32 to e^0.094 of the single filter's, its estimate from 0.96 σ to 0.77 σ). Monocular scale drift is still
// correctable at a loop: it lives in each submap's exported information (its weak direction),
// not in the units. A link after a lost track does not exist (previous_id = −1), so a fresh
// start keeps a free scale. Note r_h depends on s_i (base i's units) but not on s_next.
//
// No next base (the last submap, or one whose successor started after a lost track): the
// end-pose columns are marginalised out of RᵀR first, and only the feature part is used.
//
// The hand-off velocity (the constant-velocity model's v, ω) carries information from one
// submap to the next, so it is a variable of the problem: one 6-double block per link
// i → next, u = [s_i·v | ω] in world units (camera axes), shared by submap i's end-velocity
// rows [v̂_end − u_v/s_i ; ω̂_end − u_ω] and the next submap's start-velocity rows
// [v̂_start − u_v/s_next ; ω̂_start − u_ω] (its export has had the inherited velocity prior
// subtracted, local/submap/submap_builder.hpp). Velocity columns without a partner in the problem are
// marginalised like the end pose.
//
// Loops need no terms of their own: a verified loop means two submaps observed the same
// feature ids, and those are one landmark variable here, so every accepted loop edge of the
// pose graph is already implied by the features (and a rejected one cannot bend anything
// beyond what its shared ids say). Which copies of an id are the same landmark is the caller's
// decision: `srslam run` relabels copies that no accepted link ties together
// (global/mapper/submap_joiner.hpp), so only verified loops close through the ids.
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
#include "global/graph/solver_options.hpp"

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
  // σ of the hand-off's log-scale row log(s_i/s_next) (see the header). The hand-off is a rigid
  // change of frame, so for one filter's exact information the units do not change and the row
  // is a constraint (1e-6: what tests/test_joining_matches_single_filter.cpp uses). The default
  // is the scale drift per submap the pose graph allows too (odometry_log_scale_sigma, 0.02):
  // the filters' scale information is over-confident (the join's χ² of the first submap is
  // 680 on 189 rows on the 5 000-frame loop), and with the units held the join could not
  // spread a loop's scale correction: measured in session 7 (README) the joined ATE was 0.38 m
  // instead of 0.10 m there, 0.74 instead of 0.08 m over 20 000 frames, 0.12 instead of 0.07 m
  // on loop seed 1. ≤ 0: no row, the relative scale left to the shared landmarks and
  // velocities (what format 2 did).
  double handoff_log_scale_sigma = 0.02;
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
  // The hand-off velocity u = [s·v | ω] of each velocity link, keyed by the earlier submap's id.
  std::map<long, Eigen::Matrix<double, 6, 1>> link_velocities;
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
  long velocity_links = 0;         // hand-offs whose velocity is a shared variable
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

// The same for any set of columns: the upper factor over the columns with keep[c] true (in
// their order) of the Schur complement that marginalises the others. Empty for a wrong shape
// or non-finite input.
Eigen::MatrixXd marginalise_columns(const Eigen::MatrixXd& sqrt_information, const std::vector<bool>& keep);

// The factor a record contributes: its exported R with the end pose marginalised unless
// with_next, the end velocity unless end_link (which needs with_next) and the start velocity
// unless start_link. Columns: [features | end pose? | end velocity? | start velocity?]. With all
// three false it is [features | end pose]'s marginal over the features; with_next only, the
// [features | end pose] marginal the pose graph uses. Empty for a record of the wrong shape.
// *offset (if given) gets the record's sqrt_information_offset carried through the same
// marginalisation, one per row of the result.
Eigen::MatrixXd joining_factor(const Submap& submap, bool with_next, bool end_link, bool start_link,
                               Eigen::VectorXd* offset = nullptr);

// The residual of one submap as a Ceres cost (exposed for the Jacobian tests). Parameter
// blocks in order: base i (8), the next base (8, only when with_next), the link velocity to
// the next (6, only when end_link), the link velocity from the previous (6, only when
// start_link), then one landmark (3) per feature in `features` order. sqrt_information has the
// columns of joining_factor(submap, with_next, end_link, start_link). Jacobians are analytic in the tangent and handed over in ambient form
// (J_tangent·MinusJacobian), exact because the residual ignores the quaternion's norm.
ceres::CostFunction* make_submap_joining_cost(const Submap& submap, const Eigen::MatrixXd& sqrt_information,
                                              bool with_next, bool end_link = false, bool start_link = false,
                                              double handoff_log_scale_sigma = 0.0,
                                              const Eigen::VectorXd& offset = Eigen::VectorXd());

}  // namespace srslam
