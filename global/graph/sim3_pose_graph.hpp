#pragma once
// The 7-DoF pose graph over submap bases (docs/architecture.md).
//
// A node is a base pose T_W_B (base → world) as a Sim3: monocular submaps each carry their
// own scale, so the graph must be free to move it. An edge measures Z_ij ≈ T_W_Bi⁻¹·T_W_Bj,
// base j expressed in base i, with residual r = Log(Z_ij⁻¹·T_i⁻¹·T_j) weighted by a 7×7
// square-root information L in the residual's [ρ; φ; σ] ordering. Where L comes from
// (the submap's own export, a depth-based or configured prior on the log-scale row) is the
// caller's decision; the graph takes it as given.
//
// Odometry edges enter as plain least squares. Loop edges get a robust loss and, after each
// solve, a χ² gate on their whitened squared residual (the loss not applied): the worst
// failing loop is rejected and the graph solved again until every remaining loop passes.
//
// The gauge: the chosen fixed node (by default the lowest id) is held constant. A part of the
// graph not connected to it (a track lost with no loop yet) has its own lowest node held
// constant instead, so no solve is left with a free similarity.
//
// Numerical trouble is a status in the report, never an exception or an abort.
#include <cstddef>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "common/sim3.hpp"

namespace srslam {

enum class PoseGraphEdgeKind { kOdometry, kLoop };

struct PoseGraphEdge {
  long from_id = 0;  // i
  long to_id = 0;    // j
  Sim3 measurement;  // Z_ij ≈ T_W_Bi⁻¹·T_W_Bj: base j in base i
  // L with LᵀL the information of r = Log(Z_ij⁻¹·T_i⁻¹·T_j), usually upper triangular.
  Matrix7d sqrt_information = Matrix7d::Identity();
  PoseGraphEdgeKind kind = PoseGraphEdgeKind::kOdometry;
};

enum class RobustLoss { kNone, kHuber, kCauchy };

struct Sim3PoseGraphOptions {
  int max_iterations = 50;  // per solve, Levenberg–Marquardt iterations
  int threads = 1;          // the filter competes for the two cores (docs/architecture.md)
  bool verbose = false;
  RobustLoss loop_loss = RobustLoss::kHuber;
  // Where the loss leaves the quadratic, in whitened units (standard deviations of the
  // 7-vector's norm). √χ²₇(0.99) ≈ 4.3, so a loop that would pass the gate is weighted
  // almost as plain least squares and only the gross ones are damped.
  double loop_loss_scale_sigmas = 4.0;
  // A loop is rejected when P(χ²₇ ≤ |L·r|²) exceeds this (0.99 → threshold 18.48).
  double chi2_gate_probability = 0.99;
  // Reject every failing loop of a round at once instead of only the worst. Faster with many
  // false loops, but one gross loop can bend the graph enough to fail good ones with it.
  bool reject_all_failing_per_round = false;
  // Ceres' stopping rules (relative cost change, relative step size), tighter than its
  // defaults: Levenberg–Marquardt's damping makes the last iterations of a long chain
  // converge only linearly, and the default 1e-8 step rule stops at ~1e-8 of the answer.
  double function_tolerance = 1e-10;
  double parameter_tolerance = 1e-10;
};

enum class PoseGraphStatus {
  kConverged,       // the last solve converged and every remaining loop passed the gate
  kIterationLimit,  // the last solve ran out of iterations; estimates usable, not converged
  kSolverFailure,   // Ceres could not produce a usable solution; estimates left as they were
  kInvalidInput,    // options out of range; nothing was solved
};

const char* to_string(PoseGraphStatus status);

struct PoseGraphReport {
  PoseGraphStatus status = PoseGraphStatus::kInvalidInput;
  std::string message;
  double solve_time_ms = 0.0;  // wall time of all solves, problem building included
  int solves = 0;              // one plus one per rejection round
  int iterations = 0;          // Levenberg–Marquardt iterations over all solves
  double initial_cost = 0.0;   // Ceres cost ½Σρ(|L·r|²) before the first solve
  double final_cost = 0.0;     // and after the last
  double chi2_threshold = 0.0;
  std::vector<std::size_t> rejected_loop_edges;  // edge indices, in the order rejected
  std::vector<long> fixed_node_ids;              // the gauge of each connected part
};

class Sim3PoseGraph {
 public:
  explicit Sim3PoseGraph(const Sim3PoseGraphOptions& options = {});

  // False (and nothing added) for a repeated id or a pose that is not finite with s > 0.
  bool add_node(long id, const Sim3& T_W_B);
  // The edge's index, or −1 (nothing added) for an unknown node, a self-edge, or a
  // measurement or information that is not finite.
  long add_edge(const PoseGraphEdge& edge);
  // Holds this node constant instead of the lowest id; false for an unknown id.
  bool set_fixed_node(long id);

  // Solves from the current estimates. Edges rejected here stay rejected in later calls.
  PoseGraphReport optimize();

  std::optional<Sim3> pose(long id) const;
  std::size_t num_nodes() const { return nodes_.size(); }
  std::size_t num_edges() const { return edges_.size(); }
  const PoseGraphEdge& edge(std::size_t index) const { return edges_[index].edge; }
  bool is_rejected(std::size_t index) const { return edges_[index].rejected; }
  // |L·r|² of an edge at the current estimates, no loss applied.
  double edge_chi2(std::size_t index) const;

  const Sim3PoseGraphOptions& options() const { return options_; }

 private:
  struct Node {
    long id = 0;
    Sim3 estimate;  // the pose() value; the fixed node's is returned exactly as given
  };
  struct EdgeRecord {
    PoseGraphEdge edge;
    std::size_t from = 0, to = 0;  // node indices
    bool rejected = false;
  };

  // optimize() in steps: the gauge node, then rounds of build, solve and gate until every
  // remaining loop passes, then the estimates collected.
  struct Solve;
  std::size_t gauge_node() const;
  bool start_round(Solve* solve) const;  // false: no edge left
  void solve_round(Solve* solve, PoseGraphReport* report) const;
  std::vector<std::pair<double, std::size_t>> failing_loops(const Solve& solve, double chi2_threshold) const;
  void collect(const Solve& solve);
  void reject(std::vector<std::pair<double, std::size_t>> failing, PoseGraphReport* report);

  Sim3PoseGraphOptions options_;
  std::vector<Node> nodes_;
  std::vector<EdgeRecord> edges_;
  std::unordered_map<long, std::size_t> index_of_;
  std::optional<long> fixed_id_;
};

}  // namespace srslam
