#include "global/graph/sim3_pose_graph.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <string>
#include <utility>

#include "common/chi_squared.hpp"
#include "global/graph/disjoint_sets.hpp"
#include "global/graph/sim3_ceres.hpp"
#include "global/graph/solve_outcome.hpp"
#include "global/graph/solver_options.hpp"

namespace srslam {
namespace {

constexpr int kSim3Dof = 7;

using Block = std::array<double, kSim3AmbientSize>;

bool sim3_finite(const Sim3& T) {
  return T.rotation().matrix().allFinite() && T.translation().allFinite() &&
         std::isfinite(T.scale()) && T.scale() > 0.0;
}

double whitened_chi2(const PoseGraphEdge& e, const Sim3& T_i, const Sim3& T_j) {
  const Vector7d r = sim3_relative_residual(e.measurement, T_i, T_j, nullptr, nullptr);
  const double chi2 = (e.sqrt_information * r).squaredNorm();
  // A residual that cannot be evaluated fails every gate.
  return std::isfinite(chi2) ? chi2 : std::numeric_limits<double>::infinity();
}

std::unique_ptr<ceres::LossFunction> make_loss(RobustLoss kind, double scale) {
  switch (kind) {
    case RobustLoss::kHuber: return std::make_unique<ceres::HuberLoss>(scale);
    case RobustLoss::kCauchy: return std::make_unique<ceres::CauchyLoss>(scale);
    case RobustLoss::kNone: break;
  }
  return nullptr;
}

std::string check_options(const Sim3PoseGraphOptions& o) {
  if (o.max_iterations < 1) return "max_iterations must be at least 1";
  if (o.threads < 1) return "threads must be at least 1";
  if (o.loop_loss != RobustLoss::kNone &&
      !(std::isfinite(o.loop_loss_scale_sigmas) && o.loop_loss_scale_sigmas > 0.0))
    return "loop_loss_scale_sigmas must be positive";
  if (!(o.chi2_gate_probability > 0.0 && o.chi2_gate_probability < 1.0))
    return "chi2_gate_probability must lie in (0, 1)";
  if (!(o.function_tolerance >= 0.0 && o.parameter_tolerance >= 0.0))
    return "function_tolerance and parameter_tolerance must be non-negative";
  return {};
}

ceres::Solver::Options make_solver_options(const Sim3PoseGraphOptions& o) {
  GlobalSolverOptions global;
  global.max_iterations = o.max_iterations;
  global.threads = o.threads;
  global.verbose = o.verbose;
  ceres::Solver::Options solver_options = make_sparse_cholesky_options(global);
  solver_options.function_tolerance = o.function_tolerance;
  solver_options.parameter_tolerance = o.parameter_tolerance;
  return solver_options;
}

}  // namespace

const char* to_string(PoseGraphStatus status) {
  switch (status) {
    case PoseGraphStatus::kConverged: return "converged";
    case PoseGraphStatus::kIterationLimit: return "iteration limit";
    case PoseGraphStatus::kSolverFailure: return "solver failure";
    case PoseGraphStatus::kInvalidInput: return "invalid input";
  }
  return "unknown";
}

Sim3PoseGraph::Sim3PoseGraph(const Sim3PoseGraphOptions& options) : options_(options) {}

bool Sim3PoseGraph::add_node(long id, const Sim3& T_W_B) {
  if (index_of_.count(id) != 0 || !sim3_finite(T_W_B)) return false;
  index_of_.emplace(id, nodes_.size());
  nodes_.push_back(Node{id, T_W_B});
  return true;
}

long Sim3PoseGraph::add_edge(const PoseGraphEdge& edge) {
  const auto from = index_of_.find(edge.from_id);
  const auto to = index_of_.find(edge.to_id);
  if (from == index_of_.end() || to == index_of_.end() || from == to) return -1;
  if (!sim3_finite(edge.measurement) || !edge.sqrt_information.allFinite()) return -1;
  edges_.push_back(EdgeRecord{edge, from->second, to->second, false});
  return static_cast<long>(edges_.size() - 1);
}

bool Sim3PoseGraph::set_fixed_node(long id) {
  if (index_of_.count(id) == 0) return false;
  fixed_id_ = id;
  return true;
}

std::optional<Sim3> Sim3PoseGraph::pose(long id) const {
  const auto it = index_of_.find(id);
  if (it == index_of_.end()) return std::nullopt;
  return nodes_[it->second].estimate;
}

double Sim3PoseGraph::edge_chi2(std::size_t index) const {
  const EdgeRecord& e = edges_[index];
  return whitened_chi2(e.edge, nodes_[e.from].estimate, nodes_[e.to].estimate);
}

// What optimize() carries from one rejection round to the next, and the round in progress.
struct Sim3PoseGraph::Solve {
  ceres::Solver::Options solver_options;
  std::size_t chosen_fixed = 0;  // node index of the gauge the caller chose, or of the lowest id
  // Every round starts from the estimates this call began with, so the result after a
  // rejection is what the graph would give had the rejected loop never been added, rather
  // than a warm start bent by it.
  std::vector<Block> start;
  Sim3Manifold manifold;
  std::unique_ptr<ceres::LossFunction> loop_loss;

  std::vector<std::size_t> active;  // edges not rejected, index order
  std::vector<bool> used, fixed;    // per node: an active edge touches it; it holds its part's gauge
  std::vector<Block> blocks;
  ceres::Solver::Summary summary;
};

PoseGraphReport Sim3PoseGraph::optimize() {
  const auto started = std::chrono::steady_clock::now();
  PoseGraphReport report;
  const auto finish = [&](PoseGraphStatus status, std::string message) {
    return finish_solve(report, status, std::move(message), started);
  };

  if (std::string why = check_options(options_); !why.empty())
    return finish(PoseGraphStatus::kInvalidInput, why);
  report.chi2_threshold = chi_squared_quantile(options_.chi2_gate_probability, kSim3Dof);

  Solve solve;
  solve.solver_options = make_solver_options(options_);
  if (std::string why; !solve.solver_options.IsValid(&why))
    return finish(PoseGraphStatus::kInvalidInput, why);
  solve.chosen_fixed = gauge_node();
  solve.start.resize(nodes_.size());
  for (std::size_t k = 0; k < nodes_.size(); ++k) sim3_to_parameters(nodes_[k].estimate, solve.start[k].data());
  solve.loop_loss = make_loss(options_.loop_loss, options_.loop_loss_scale_sigmas);

  for (;;) {
    if (!start_round(&solve)) return finish(PoseGraphStatus::kConverged, "no edges to optimise");
    solve_round(&solve, &report);
    if (!solve.summary.IsSolutionUsable())
      return finish(PoseGraphStatus::kSolverFailure, solve.summary.message);
    const std::vector<std::pair<double, std::size_t>> failing = failing_loops(solve, report.chi2_threshold);
    if (failing.empty()) {
      collect(solve);
      const bool converged = solve.summary.termination_type == ceres::CONVERGENCE;
      return finish(converged ? PoseGraphStatus::kConverged : PoseGraphStatus::kIterationLimit,
                    solve.summary.message);
    }
    reject(failing, &report);
  }
}

// The gauge: the chosen node, else the lowest id.
std::size_t Sim3PoseGraph::gauge_node() const {
  std::size_t chosen_fixed = 0;
  if (fixed_id_) {
    chosen_fixed = index_of_.at(*fixed_id_);
  } else {
    for (std::size_t k = 1; k < nodes_.size(); ++k)
      if (nodes_[k].id < nodes_[chosen_fixed].id) chosen_fixed = k;
  }
  return chosen_fixed;
}

bool Sim3PoseGraph::start_round(Solve* solve) const {
  solve->active.clear();
  for (std::size_t e = 0; e < edges_.size(); ++e)
    if (!edges_[e].rejected) solve->active.push_back(e);
  if (solve->active.empty()) return false;

  // Gauge per connected part: the chosen node where it belongs, else the part's lowest id.
  const std::size_t chosen_fixed = solve->chosen_fixed;
  DisjointSets parts(nodes_.size());
  std::vector<bool>& used = solve->used;
  used.assign(nodes_.size(), false);
  for (const std::size_t e : solve->active) {
    parts.join(edges_[e].from, edges_[e].to);
    used[edges_[e].from] = used[edges_[e].to] = true;
  }
  std::vector<long> gauge_of_part(nodes_.size(), -1);  // node index per root, −1 none yet
  if (used[chosen_fixed]) gauge_of_part[parts.find(chosen_fixed)] = static_cast<long>(chosen_fixed);
  for (std::size_t k = 0; k < nodes_.size(); ++k) {
    if (!used[k]) continue;
    long& g = gauge_of_part[parts.find(k)];
    if (g < 0 || (g != static_cast<long>(chosen_fixed) && nodes_[k].id < nodes_[g].id))
      g = static_cast<long>(k);
  }
  solve->fixed.assign(nodes_.size(), false);
  for (const long g : gauge_of_part)
    if (g >= 0) solve->fixed[g] = true;
  solve->blocks = solve->start;
  return true;
}

void Sim3PoseGraph::solve_round(Solve* solve, PoseGraphReport* report) const {
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<Block>& blocks = solve->blocks;
  for (const std::size_t e : solve->active) {
    const EdgeRecord& rec = edges_[e];
    ceres::LossFunction* loss = rec.edge.kind == PoseGraphEdgeKind::kLoop ? solve->loop_loss.get() : nullptr;
    problem.AddResidualBlock(Sim3RelativePoseCost::Create(rec.edge.measurement, rec.edge.sqrt_information),
                             loss, blocks[rec.from].data(), blocks[rec.to].data());
  }
  report->fixed_node_ids.clear();
  for (std::size_t k = 0; k < nodes_.size(); ++k) {
    if (!solve->used[k]) continue;
    problem.SetManifold(blocks[k].data(), &solve->manifold);
    if (solve->fixed[k]) {
      problem.SetParameterBlockConstant(blocks[k].data());
      report->fixed_node_ids.push_back(nodes_[k].id);
    }
  }

  ceres::Solver::Summary& summary = solve->summary;
  summary = ceres::Solver::Summary();
  ceres::Solve(solve->solver_options, &problem, &summary);
  if (report->solves == 0) report->initial_cost = summary.initial_cost;
  ++report->solves;
  // Ceres lists the initial evaluation as iteration 0; count only the steps after it.
  report->iterations += std::max(0, static_cast<int>(summary.iterations.size()) - 1);
  report->final_cost = summary.final_cost;
}

// The gate, on the loops only: odometry is the graph's backbone and is never dropped.
std::vector<std::pair<double, std::size_t>> Sim3PoseGraph::failing_loops(const Solve& solve,
                                                                         double chi2_threshold) const {
  std::vector<std::pair<double, std::size_t>> failing;
  for (const std::size_t e : solve.active) {
    const EdgeRecord& rec = edges_[e];
    if (rec.edge.kind != PoseGraphEdgeKind::kLoop) continue;
    const double chi2 = whitened_chi2(rec.edge, sim3_from_parameters(solve.blocks[rec.from].data()),
                                      sim3_from_parameters(solve.blocks[rec.to].data()));
    if (!(chi2 <= chi2_threshold)) failing.emplace_back(chi2, e);
  }
  return failing;
}

void Sim3PoseGraph::collect(const Solve& solve) {
  for (std::size_t k = 0; k < nodes_.size(); ++k)
    if (solve.used[k] && !solve.fixed[k]) nodes_[k].estimate = sim3_from_parameters(solve.blocks[k].data());
}

void Sim3PoseGraph::reject(std::vector<std::pair<double, std::size_t>> failing, PoseGraphReport* report) {
  // Worst first, ties by index, so the order is reproducible.
  std::sort(failing.begin(), failing.end(),
            [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
  if (!options_.reject_all_failing_per_round) failing.resize(1);
  for (const auto& f : failing) {
    edges_[f.second].rejected = true;
    report->rejected_loop_edges.push_back(f.second);
  }
}

}  // namespace srslam
