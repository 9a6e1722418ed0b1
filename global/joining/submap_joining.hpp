#pragma once
// Submap joining (docs/architecture.md): one least-squares problem over
// every submap base and every global landmark, in which each closed submap contributes its
// own exported information (docs/algorithm.md §11) as a single whitened residual block. This is
// what turns a set of submaps into one map; the pose graph only supplies the starting point.
//
// Variables. Each base T_W_Bi is a Sim3 in an 8-double block with Sim3Manifold (right
// perturbation, global/graph/sim3_ceres.hpp); each landmark is a world XYZ in a 3-double block,
// keyed by feature id, so the same id in two submaps is one variable.
//
// One submap's residual block (global/joining/submap_joining_cost.hpp) compares its features
// with the landmarks, its end pose with the next base, and its hand-off velocities with the
// link variables; its weight is the record's factor (global/joining/submap_factor.hpp).
//
// The hand-off velocity carries information from one submap to the next, so it is a variable
// of the problem: one 6-double block per link i → next, u = [s_i·v | ω] in world units, shared
// by submap i's end-velocity rows and the next submap's start-velocity rows.
//
// No next base (the last submap, or one whose successor started after a lost track): the
// end-pose columns are marginalised out of RᵀR first, and only the feature part is used.
// Velocity columns without a partner in the problem are marginalised like the end pose.
//
// Loops by shared ids need no terms of their own: a verified loop means two submaps observed
// the same feature ids, and those are one landmark variable here, so such a loop edge of the
// pose graph is already implied by the features (and a rejected one cannot bend anything
// beyond what its shared ids say). A loop between different ids (descriptor matches on video)
// comes as a BaseEdge, the pose graph's own edge between the two bases, or as LandmarkTies. Which copies of an id are the same landmark is the caller's
// decision: `srslam run` relabels copies that no accepted link ties together
// (global/mapper/submap_joiner.hpp), so only verified loops close through the ids.
//
// Gauge: 7 DoF per connected part (submaps linked by an end pose or a shared landmark), held
// by keeping that part's lowest base id (or the chosen one) constant. Monocular scale between
// submaps is then fixed by the shared landmarks, not by a prior.
//
// Determinism: submaps in input order, landmarks in id order, one thread by default, no
// hashed containers where order matters. Numerical trouble is a status, never a throw.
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
  // σ of the hand-off's log-scale row log(s_i/s_next) (global/joining/submap_joining_cost.hpp).
  // The hand-off is a rigid change of frame, so for one filter's exact information the units do
  // not change and the row is a constraint (1e-6: what tests/test_joining_matches_single_filter.cpp
  // uses). Each base's scale also stands for the mean scale of its submap's content, which drifts
  // within a submap, so a small σ lets a loop's scale correction spread over the chain. The
  // default was chosen on the regression loops (docs/results.md, 2026-12-22: 0.005 against 1e-6,
  // 0.01 and 0.02) and checked on loops no setting was tuned on; before the first submap's
  // inverse-depth prior came from the scene, its over-confident export needed 0.02. ≤ 0: no
  // row, the relative scale left to the shared landmarks and velocities.
  double handoff_log_scale_sigma = 0.005;
  // The joiner (global/mapper/submap_joiner.hpp) ties the landmarks of each descriptor pair of
  // an accepted loop (LandmarkTie) instead of taking its base edge. Off by default: on the
  // 6000-frame rendered loop it gives 0.009 % against the edges' 0.011 %, but the final join
  // takes 16.6 s against 1.8 s, 48 % of the run (docs/findings.md).
  bool tie_descriptor_pairs = false;
  // A loop that no shared id carries (a descriptor loop, unless its pairs are tied) enters the
  // join as its pose-graph edge between the two bases (BaseEdge), so that the join closes the
  // loops the pose graph closes. The edge only links two bases: the solve costs what it costs
  // without the loop, where ties join the landmarks of both ends and fill the factorisation.
  bool edges_for_descriptor_loops = true;
  // Where a base edge's Huber loss leaves the quadratic, in whitened units, as in the pose graph.
  double base_edge_loss_sigmas = 4.0;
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
  // Where the join puts the last camera of each submap that no next base follows (the last
  // one, or one cut off by a lost track), as the pose of a base there: the end pose free, the
  // rest held at the solution. Frames follow it (global/graph/trajectory_assembly.hpp).
  std::map<long, Sim3> free_end_poses;
  std::map<long, Eigen::Matrix3d> landmark_covariances;  // when asked for and computable
  bool covariances_computed = false;
  std::vector<long> fixed_base_ids;            // the gauge of each connected part
  // Per submap, |R·e|² at the solution (its residual's dimension is the row count of the
  // factor that was used).
  std::map<long, double> submap_chi2;
  // Per base edge in the problem (input order), |L·r|² at the solution, the loss not applied:
  // a loop the join would not close shows here, as it would in the pose graph's χ² gate.
  struct BaseEdgeChi2 {
    long from_id = 0, to_id = 0;
    double chi2 = 0.0;
  };
  std::vector<BaseEdgeChi2> base_edge_chi2;

  int iterations = 0;        // LM steps after the initial evaluation
  double initial_cost = 0.0; // Ceres cost ½Σ|R·e|²
  double final_cost = 0.0;
  double solve_time_ms = 0.0;  // wall time, problem building included

  long submaps_with_end_pose = 0;  // residual includes the end pose to a next base
  long submaps_marginalised = 0;   // no next base: end pose marginalised out
  long velocity_links = 0;         // hand-offs whose velocity is a shared variable
  long ambiguous_links = 0;        // a second submap naming the same previous_id (ignored link)
  long landmarks_initialised_from_submap = 0;  // no (finite) initial landmark was given
  long base_edges = 0;          // base edges in the problem
  long base_edges_skipped = 0;  // an end not in the problem, both ends one base, or not finite
  std::vector<long> skipped_submap_ids;        // no initial base, bad shape or non-finite data
};

// Two landmarks (by feature id, after any relabelling) that a loop's descriptor match says are
// one point, to within sigma (world units): a soft tie with a Cauchy loss, so that a pair the
// exports disagree with loses its pull instead of bending the map.
struct LandmarkTie {
  long a = 0, b = 0;
  double sigma = 0.0;
};

// A relative Sim3 between two bases, T_from⁻¹·T_to ≈ T_from_to, with the residual and the
// square-root information of a pose-graph edge (global/graph/sim3_pose_graph.hpp): how a loop
// that pairs different ids (appearance matches on video) closes in the join.
struct BaseEdge {
  long from_id = 0, to_id = 0;
  Sim3 T_from_to;
  Matrix7d sqrt_information = Matrix7d::Identity();
};

// The submaps' ids must be unique; each needs an initial base. Landmarks missing from
// initial_landmarks start at T_W_B·X̂ of the first submap (input order) holding them.
JoiningResult join_submaps(const std::vector<Submap>& submaps, const std::map<long, Sim3>& initial_bases,
                           const std::map<long, Eigen::Vector3d>& initial_landmarks,
                           const JoiningOptions& options = {}, const std::vector<LandmarkTie>& ties = {},
                           const std::vector<BaseEdge>& base_edges = {});

}  // namespace srslam
