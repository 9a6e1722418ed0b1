#include "global/joining/submap_joining.hpp"

#include <ceres/autodiff_cost_function.h>
#include <ceres/covariance.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <set>
#include <utility>

#include "global/graph/disjoint_sets.hpp"
#include "global/graph/sim3_ceres.hpp"
#include "global/graph/solve_outcome.hpp"
#include "global/joining/submap_factor.hpp"
#include "global/joining/submap_joining_cost.hpp"

namespace srslam {
namespace {

using BaseBlock = std::array<double, kSim3AmbientSize>;
using LandmarkBlock = std::array<double, 3>;
using VelocityBlock = std::array<double, 6>;

constexpr std::size_t kNone = static_cast<std::size_t>(-1);

// What the record must satisfy to enter the problem at all.
bool submap_usable(const Submap& s) {
  if (s.sqrt_information.cols() != s.exported_columns() || !s.sqrt_information.allFinite()) return false;
  if (!s.end_velocity.allFinite() || !s.start_velocity.allFinite()) return false;
  if (!s.end_pose_base.translation().allFinite() || !s.end_pose_base.rotation().matrix().allFinite())
    return false;
  std::set<long> ids;
  for (const SubmapFeature& feature : s.features)
    if (!feature.position_base.allFinite() || !ids.insert(feature.id).second) return false;
  return true;
}

bool check_options(const JoiningOptions& o, std::string* why) {
  const auto bad = [&](const char* text) {
    *why = text;
    return false;
  };
  if (o.solver.max_iterations < 0) return bad("max_iterations must be ≥ 0");
  if (o.solver.threads < 1) return bad("threads must be ≥ 1");
  if (!std::isfinite(o.handoff_log_scale_sigma)) return bad("handoff_log_scale_sigma must be finite");
  for (const double t : {o.function_tolerance, o.parameter_tolerance, o.gradient_tolerance})
    if (!(t >= 0.0) || !std::isfinite(t)) return bad("tolerances must be finite and ≥ 0");
  if (!(o.base_edge_loss_sigmas > 0.0) || !std::isfinite(o.base_edge_loss_sigmas))
    return bad("base_edge_loss_sigmas must be finite and > 0");
  return true;
}

// The problem's variables and how the submaps share them. A submap index k is into `used` (the
// usable submaps, input order), a landmark index l into `landmark_ids` (ascending).
struct JoiningProblem {
  std::vector<const Submap*> used;
  std::map<long, std::size_t> index_of;  // submap id → index into `used`
  std::vector<BaseBlock> bases;
  std::vector<std::size_t> next;           // odometry link k → next[k], or kNone
  std::vector<bool> end_link, start_link;  // the velocity of k → next[k] is a variable
  std::vector<std::size_t> previous;       // the k whose velocity link ends here
  std::vector<VelocityBlock> velocity;     // the link variable of k → next[k]
  std::vector<Eigen::MatrixXd> factors;    // what each submap contributes; empty: nothing
  std::vector<Eigen::VectorXd> offsets;
  std::map<long, std::size_t> landmark_index;  // feature id → landmark index, ids ascending
  std::vector<long> landmark_ids;
  std::vector<LandmarkBlock> landmarks;
  std::vector<std::size_t> first_holder;  // per landmark, the first contributing submap holding it
  std::vector<bool> in_problem;           // a residual block touches the base
  std::vector<bool> fixed;                // the base holds its part's gauge

  bool contributes(std::size_t k) const { return factors[k].rows() > 0; }
};

// Usable submaps, input order; their bases as blocks.
void select_submaps(const std::vector<Submap>& submaps, const std::map<long, Sim3>& initial_bases,
                    JoiningProblem* P, JoiningResult* result) {
  for (const Submap& s : submaps) {
    const auto base = initial_bases.find(s.id);
    BaseBlock block{};
    if (base != initial_bases.end()) sim3_to_parameters(base->second, block.data());
    if (base == initial_bases.end() || !sim3_parameters_valid(block.data()) || P->index_of.count(s.id) != 0 ||
        !submap_usable(s)) {
      result->skipped_submap_ids.push_back(s.id);
      continue;
    }
    P->index_of.emplace(s.id, P->used.size());
    P->used.push_back(&s);
    P->bases.push_back(block);
  }
}

// Odometry links: next[p] is the first submap (input order) naming p as previous_id.
void link_submaps(JoiningProblem* P, JoiningResult* result) {
  const std::vector<const Submap*>& used = P->used;
  P->next.assign(used.size(), kNone);
  for (std::size_t k = 0; k < used.size(); ++k) {
    const auto p = P->index_of.find(used[k]->previous_id);
    if (used[k]->previous_id < 0 || p == P->index_of.end() || p->second == k) continue;
    if (P->next[p->second] == kNone)
      P->next[p->second] = k;
    else
      ++result->ambiguous_links;
  }
}

// Velocity links: the end velocity of k and the start velocity of next[k] are one variable
// when both records export them; otherwise each side's velocity columns are marginalised.
void link_velocities(JoiningProblem* P, JoiningResult* result) {
  const std::vector<const Submap*>& used = P->used;
  const std::vector<std::size_t>& next = P->next;
  P->end_link.assign(used.size(), false);
  P->start_link.assign(used.size(), false);
  for (std::size_t k = 0; k < used.size(); ++k)
    if (next[k] != kNone && used[k]->exports_end_velocity && used[next[k]]->exports_start_velocity) {
      P->end_link[k] = true;
      P->start_link[next[k]] = true;
      ++result->velocity_links;
    }
  P->previous.assign(used.size(), kNone);
  for (std::size_t k = 0; k < used.size(); ++k)
    if (P->end_link[k]) P->previous[next[k]] = k;
  // The link variable of k → next[k], in world units: [s_k·v̂_end | ω̂_end] from the initial base.
  P->velocity.resize(used.size());
  for (std::size_t k = 0; k < used.size(); ++k) {
    const double s_k = sim3_from_parameters(P->bases[k].data()).scale();
    for (int a = 0; a < 3; ++a) {
      P->velocity[k][a] = s_k * used[k]->end_velocity(a);
      P->velocity[k][3 + a] = used[k]->end_velocity(3 + a);
    }
  }
}

// The factor each submap contributes; an empty one contributes nothing.
void make_factors(JoiningProblem* P) {
  P->factors.resize(P->used.size());
  P->offsets.resize(P->used.size());
  for (std::size_t k = 0; k < P->used.size(); ++k)
    P->factors[k] = joining_factor(*P->used[k], P->next[k] != kNone, P->end_link[k], P->start_link[k],
                                   &P->offsets[k]);
}

// Landmarks of the contributing submaps, id order; the first holder (input order) both
// initialises a missing one and links the submaps that share it into one gauge part.
void collect_landmarks(const std::map<long, Eigen::Vector3d>& initial_landmarks, JoiningProblem* P,
                       JoiningResult* result) {
  const std::vector<const Submap*>& used = P->used;
  for (std::size_t k = 0; k < used.size(); ++k)
    if (P->contributes(k))
      for (const SubmapFeature& f : used[k]->features) P->landmark_index.emplace(f.id, 0);
  for (auto& [id, index] : P->landmark_index) {
    index = P->landmark_ids.size();
    P->landmark_ids.push_back(id);
  }
  P->landmarks.resize(P->landmark_ids.size());
  P->first_holder.assign(P->landmark_ids.size(), kNone);
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!P->contributes(k)) continue;
    for (const SubmapFeature& f : used[k]->features) {
      const std::size_t l = P->landmark_index.at(f.id);
      if (P->first_holder[l] != kNone) continue;
      P->first_holder[l] = k;
      const auto given = initial_landmarks.find(f.id);
      Eigen::Vector3d X;
      if (given != initial_landmarks.end() && given->second.allFinite()) {
        X = given->second;
      } else {
        X = sim3_from_parameters(P->bases[k].data()) * f.position_base;
        ++result->landmarks_initialised_from_submap;
      }
      std::copy(X.data(), X.data() + 3, P->landmarks[l].begin());
    }
  }
}

// The base edges whose two ends are distinct bases of the problem, as index pairs.
std::vector<std::pair<std::size_t, std::size_t>> edge_ends(const std::vector<BaseEdge>& edges,
                                                           const JoiningProblem& P) {
  std::vector<std::pair<std::size_t, std::size_t>> ends;
  for (const BaseEdge& e : edges) {
    const auto a = P.index_of.find(e.from_id), b = P.index_of.find(e.to_id);
    const bool valid = e.T_from_to.translation().allFinite() && e.T_from_to.rotation().matrix().allFinite() &&
                       e.T_from_to.scale() > 0.0 && e.sqrt_information.allFinite();
    if (a == P.index_of.end() || b == P.index_of.end() || a->second == b->second || !valid)
      ends.emplace_back(kNone, kNone);
    else
      ends.emplace_back(a->second, b->second);
  }
  return ends;
}

// Gauge parts: bases tied by an end pose, a shared landmark or a base edge.
void choose_gauge(const JoiningOptions& options, const std::vector<std::pair<std::size_t, std::size_t>>& edges,
                  JoiningProblem* P) {
  const std::vector<const Submap*>& used = P->used;
  DisjointSets parts(used.size());
  P->in_problem.assign(used.size(), false);
  for (const auto& [a, b] : edges) {
    if (a == kNone) continue;
    parts.join(a, b);
    P->in_problem[a] = P->in_problem[b] = true;
  }
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!P->contributes(k)) continue;
    P->in_problem[k] = true;
    if (P->next[k] != kNone) {
      parts.join(k, P->next[k]);
      P->in_problem[P->next[k]] = true;
    }
    for (const SubmapFeature& f : used[k]->features) parts.join(k, P->first_holder[P->landmark_index.at(f.id)]);
  }
  std::vector<std::size_t> gauge_of_part(used.size(), kNone);  // per root
  if (options.fixed_base) {
    const auto chosen = P->index_of.find(*options.fixed_base);
    if (chosen != P->index_of.end() && P->in_problem[chosen->second])
      gauge_of_part[parts.find(chosen->second)] = chosen->second;
  }
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!P->in_problem[k]) continue;
    std::size_t& g = gauge_of_part[parts.find(k)];
    const bool chosen = options.fixed_base && g != kNone && used[g]->id == *options.fixed_base;
    if (g == kNone || (!chosen && used[k]->id < used[g]->id)) g = k;
  }
  P->fixed.assign(used.size(), false);
  for (const std::size_t g : gauge_of_part)
    if (g != kNone) P->fixed[g] = true;
}

bool build_joining_problem(const std::vector<Submap>& submaps, const std::map<long, Sim3>& initial_bases,
                           const std::map<long, Eigen::Vector3d>& initial_landmarks, const JoiningOptions& options,
                           const std::vector<BaseEdge>& base_edges, JoiningProblem* P,
                           std::vector<std::pair<std::size_t, std::size_t>>* edges, JoiningResult* result) {
  select_submaps(submaps, initial_bases, P, result);
  if (P->used.empty()) return false;
  link_submaps(P, result);
  link_velocities(P, result);
  make_factors(P);
  collect_landmarks(initial_landmarks, P, result);
  *edges = edge_ends(base_edges, *P);
  choose_gauge(options, *edges, P);
  return true;
}

// One residual block per contributing submap, input order; the ids pair them with their submaps.
std::vector<std::pair<long, ceres::ResidualBlockId>> add_residuals(const JoiningOptions& options,
                                                                   JoiningProblem* P, ceres::Problem* problem,
                                                                   JoiningResult* result) {
  // With the scales held (kTranslation, kConstant) the hand-off's scale row is a constant: left out.
  const double scale_row_sigma = options.base_freedom == BaseFreedom::kSim3 ? options.handoff_log_scale_sigma : 0.0;
  const std::vector<const Submap*>& used = P->used;
  std::vector<std::pair<long, ceres::ResidualBlockId>> residual_ids;
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!P->contributes(k)) continue;
    const bool with_next = P->next[k] != kNone;
    std::vector<double*> blocks{P->bases[k].data()};
    if (with_next) blocks.push_back(P->bases[P->next[k]].data());
    if (P->end_link[k]) blocks.push_back(P->velocity[k].data());
    if (P->start_link[k]) blocks.push_back(P->velocity[P->previous[k]].data());
    for (const SubmapFeature& f : used[k]->features)
      blocks.push_back(P->landmarks[P->landmark_index.at(f.id)].data());
    residual_ids.emplace_back(
        used[k]->id, problem->AddResidualBlock(
                         make_submap_joining_cost(*used[k], P->factors[k], with_next, P->end_link[k],
                                                  P->start_link[k], scale_row_sigma, P->offsets[k]),
                         nullptr, blocks));
    ++(with_next ? result->submaps_with_end_pose : result->submaps_marginalised);
  }
  return residual_ids;
}

// The manifolds the bases move on; Ceres does not own them.
struct BaseManifolds {
  Sim3Manifold sim3;
  // [t | q, s]: only the translation moves. The cost's ambient t-columns are exact
  // derivatives (a change Δ of t is the tangent step ρ = Rᵀ·Δ/s), so Euclidean steps are right.
  ceres::SubsetManifold translation_only{kSim3AmbientSize, {3, 4, 5, 6, 7}};
};

void set_base_freedom(const JoiningOptions& options, JoiningProblem* P, BaseManifolds* manifolds,
                      ceres::Problem* problem, JoiningResult* result) {
  for (std::size_t k = 0; k < P->used.size(); ++k) {
    if (!P->in_problem[k]) continue;
    if (P->fixed[k]) result->fixed_base_ids.push_back(P->used[k]->id);
    if (P->fixed[k] || options.base_freedom == BaseFreedom::kConstant) {
      problem->SetParameterBlockConstant(P->bases[k].data());
    } else if (options.base_freedom == BaseFreedom::kTranslation) {
      problem->SetManifold(P->bases[k].data(), &manifolds->translation_only);
    } else {
      problem->SetManifold(P->bases[k].data(), &manifolds->sim3);
    }
  }
}

// Solves from the blocks' values; a solution Ceres cannot vouch for puts the initial ones back.
ceres::Solver::Summary solve(const ceres::Solver::Options& solver_options, ceres::Problem* problem,
                             JoiningProblem* P, JoiningResult* result) {
  const std::vector<BaseBlock> initial_base_blocks = P->bases;
  const std::vector<LandmarkBlock> initial_landmark_blocks = P->landmarks;
  const std::vector<VelocityBlock> initial_velocity_blocks = P->velocity;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, problem, &summary);
  result->initial_cost = summary.initial_cost;
  result->final_cost = summary.final_cost;
  result->iterations = std::max(0, static_cast<int>(summary.iterations.size()) - 1);
  if (!summary.IsSolutionUsable()) {
    P->bases = initial_base_blocks;
    P->landmarks = initial_landmark_blocks;
    P->velocity = initial_velocity_blocks;
  }
  return summary;
}

void publish(const JoiningProblem& P, const std::map<long, Sim3>& initial_bases, const JoiningOptions& options,
             JoiningResult* result) {
  // A base that cannot move is returned exactly as given, not through its quaternion.
  const bool all_held = options.base_freedom == BaseFreedom::kConstant;
  for (std::size_t k = 0; k < P.used.size(); ++k)
    result->bases[P.used[k]->id] = P.in_problem[k] && !P.fixed[k] && !all_held
                                       ? sim3_from_parameters(P.bases[k].data())
                                       : initial_bases.at(P.used[k]->id);
  for (std::size_t l = 0; l < P.landmarks.size(); ++l)
    result->landmarks[P.landmark_ids[l]] = Eigen::Vector3d(P.landmarks[l][0], P.landmarks[l][1], P.landmarks[l][2]);
  for (std::size_t k = 0; k < P.used.size(); ++k)
    if (P.end_link[k])
      result->link_velocities[P.used[k]->id] = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(P.velocity[k].data());
}

void record_chi2(const std::vector<std::pair<long, ceres::ResidualBlockId>>& residual_ids, ceres::Problem* problem,
                 JoiningResult* result) {
  for (const auto& [id, rid] : residual_ids) {
    double cost = 0.0;
    if (problem->EvaluateResidualBlock(rid, false, &cost, nullptr, nullptr)) result->submap_chi2[id] = 2.0 * cost;
  }
}

// The landmarks' covariances at the solution; the message says why there are none.
std::string landmark_covariances(const JoiningOptions& options, const JoiningProblem& P, ceres::Problem* problem,
                                 JoiningResult* result) {
  if (!options.compute_landmark_covariances || P.landmarks.empty()) return {};
  ceres::Covariance::Options cov_options;
  cov_options.algorithm_type = ceres::SPARSE_QR;
  cov_options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  cov_options.num_threads = options.solver.threads;
  ceres::Covariance covariance(cov_options);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (const LandmarkBlock& b : P.landmarks) pairs.emplace_back(b.data(), b.data());
  result->covariances_computed = covariance.Compute(pairs, problem);
  if (!result->covariances_computed) return "; landmark covariances not computable (rank-deficient Jacobian)";
  for (std::size_t l = 0; l < P.landmarks.size(); ++l) {
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> C;
    covariance.GetCovarianceBlock(P.landmarks[l].data(), P.landmarks[l].data(), C.data());
    result->landmark_covariances[P.landmark_ids[l]] = C;
  }
  return {};
}

// The end pose of each submap that no next base follows, given the solution. The problem
// marginalised it (nothing shares it); the frames of that submap still need to know where the
// join puts their last camera (global/graph/trajectory_assembly.hpp). It is the submap's own
// factor with the end pose and end velocity free and everything else held at the solution: a
// small problem of 14 variables per submap, solved from the filter's end pose.
void estimate_free_ends(const JoiningOptions& options, const ceres::Solver::Options& solver_options,
                        const JoiningProblem& P, JoiningResult* result) {
  const double scale_row_sigma = options.base_freedom == BaseFreedom::kSim3 ? options.handoff_log_scale_sigma : 0.0;
  for (std::size_t k = 0; k < P.used.size(); ++k) {
    const Submap& s = *P.used[k];
    if (!P.contributes(k) || P.next[k] != kNone) continue;
    const bool end_velocity = s.exports_end_velocity;
    Eigen::VectorXd offset;
    const Eigen::MatrixXd factor = joining_factor(s, true, end_velocity, P.start_link[k], &offset);
    if (factor.rows() == 0) continue;
    BaseBlock base = P.bases[k];
    BaseBlock end{};
    const Sim3 T_W_B = sim3_from_parameters(base.data());
    sim3_to_parameters(T_W_B * Sim3::from_se3(s.end_pose_base), end.data());
    VelocityBlock velocity{};
    for (int a = 0; a < 3; ++a) {
      velocity[a] = T_W_B.scale() * s.end_velocity(a);
      velocity[3 + a] = s.end_velocity(3 + a);
    }
    VelocityBlock start = P.start_link[k] ? P.velocity[P.previous[k]] : VelocityBlock{};
    std::vector<LandmarkBlock> landmarks;
    for (const SubmapFeature& f : s.features) landmarks.push_back(P.landmarks[P.landmark_index.at(f.id)]);

    ceres::Problem::Options problem_options;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    std::vector<double*> blocks{base.data(), end.data()};
    if (end_velocity) blocks.push_back(velocity.data());
    if (P.start_link[k]) blocks.push_back(start.data());
    for (LandmarkBlock& l : landmarks) blocks.push_back(l.data());
    problem.AddResidualBlock(
        make_submap_joining_cost(s, factor, true, end_velocity, P.start_link[k], scale_row_sigma, offset), nullptr,
        blocks);
    Sim3Manifold sim3;
    problem.SetManifold(end.data(), &sim3);
    for (double* b : blocks)
      if (b != end.data() && b != velocity.data()) problem.SetParameterBlockConstant(b);
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options, &problem, &summary);
    if (summary.IsSolutionUsable()) result->free_end_poses[s.id] = sim3_from_parameters(end.data());
  }
}

}  // namespace

const char* to_string(JoiningStatus status) {
  switch (status) {
    case JoiningStatus::kConverged: return "converged";
    case JoiningStatus::kIterationLimit: return "iteration limit";
    case JoiningStatus::kSolverFailure: return "solver failure";
    case JoiningStatus::kInvalidInput: return "invalid input";
  }
  return "unknown";
}

namespace {

// (X_a − X_b)/σ: one tie of LandmarkTie.
struct TieResidual {
  double inverse_sigma;
  template <typename T>
  bool operator()(const T* a, const T* b, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = (a[k] - b[k]) * inverse_sigma;
    return true;
  }
};

void add_ties(const std::vector<LandmarkTie>& ties, JoiningProblem* P, ceres::Problem* problem) {
  for (const LandmarkTie& t : ties) {
    const auto a = P->landmark_index.find(t.a), b = P->landmark_index.find(t.b);
    if (a == P->landmark_index.end() || b == P->landmark_index.end() || a->second == b->second || !(t.sigma > 0.0))
      continue;
    problem->AddResidualBlock(new ceres::AutoDiffCostFunction<TieResidual, 3, 3, 3>(new TieResidual{1.0 / t.sigma}),
                              new ceres::CauchyLoss(1.0), P->landmarks[a->second].data(), P->landmarks[b->second].data());
  }
}

// Each base edge as a pose-graph loop: L·Log(Z⁻¹·T_from⁻¹·T_to) with a Huber loss.
std::vector<std::pair<std::size_t, ceres::ResidualBlockId>> add_base_edges(
    const std::vector<BaseEdge>& edges, const std::vector<std::pair<std::size_t, std::size_t>>& ends,
    const JoiningOptions& options, JoiningProblem* P, ceres::Problem* problem, JoiningResult* result) {
  std::vector<std::pair<std::size_t, ceres::ResidualBlockId>> ids;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const auto [a, b] = ends[e];
    if (a == kNone) {
      ++result->base_edges_skipped;
      continue;
    }
    ids.emplace_back(e, problem->AddResidualBlock(
                            Sim3RelativePoseCost::Create(edges[e].T_from_to, edges[e].sqrt_information),
                            new ceres::HuberLoss(options.base_edge_loss_sigmas), P->bases[a].data(),
                            P->bases[b].data()));
    ++result->base_edges;
  }
  return ids;
}

void record_base_edge_chi2(const std::vector<BaseEdge>& edges,
                           const std::vector<std::pair<std::size_t, ceres::ResidualBlockId>>& ids,
                           ceres::Problem* problem, JoiningResult* result) {
  for (const auto& [e, rid] : ids) {
    double cost = 0.0;
    if (problem->EvaluateResidualBlock(rid, false, &cost, nullptr, nullptr))
      result->base_edge_chi2.push_back({edges[e].from_id, edges[e].to_id, 2.0 * cost});
  }
}

}  // namespace

JoiningResult join_submaps(const std::vector<Submap>& submaps, const std::map<long, Sim3>& initial_bases,
                           const std::map<long, Eigen::Vector3d>& initial_landmarks,
                           const JoiningOptions& options, const std::vector<LandmarkTie>& ties,
                           const std::vector<BaseEdge>& base_edges) {
  const auto started = std::chrono::steady_clock::now();
  JoiningResult result;
  const auto finish = [&](JoiningStatus status, std::string message) {
    return finish_solve(result, status, std::move(message), started);
  };

  std::string why;
  if (!check_options(options, &why)) return finish(JoiningStatus::kInvalidInput, why);
  ceres::Solver::Options solver_options = make_sparse_cholesky_options(options.solver);
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  if (!solver_options.IsValid(&why)) return finish(JoiningStatus::kInvalidInput, why);

  JoiningProblem P;
  std::vector<std::pair<std::size_t, std::size_t>> edge_index;
  if (!build_joining_problem(submaps, initial_bases, initial_landmarks, options, base_edges, &P, &edge_index,
                             &result))
    return finish(JoiningStatus::kInvalidInput, "no usable submap");

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  const std::vector<std::pair<long, ceres::ResidualBlockId>> residual_ids =
      add_residuals(options, &P, &problem, &result);
  if (residual_ids.empty()) {
    publish(P, initial_bases, options, &result);
    return finish(JoiningStatus::kConverged, "no submap carries information: nothing to join");
  }
  add_ties(ties, &P, &problem);
  const std::vector<std::pair<std::size_t, ceres::ResidualBlockId>> edge_ids =
      add_base_edges(base_edges, edge_index, options, &P, &problem, &result);
  BaseManifolds manifolds;
  set_base_freedom(options, &P, &manifolds, &problem, &result);

  const ceres::Solver::Summary summary = solve(solver_options, &problem, &P, &result);
  publish(P, initial_bases, options, &result);
  if (!summary.IsSolutionUsable()) return finish(JoiningStatus::kSolverFailure, summary.message);
  record_chi2(residual_ids, &problem, &result);
  record_base_edge_chi2(base_edges, edge_ids, &problem, &result);
  estimate_free_ends(options, solver_options, P, &result);
  const std::string covariance_message = landmark_covariances(options, P, &problem, &result);
  const bool converged = summary.termination_type == ceres::CONVERGENCE;
  return finish(converged ? JoiningStatus::kConverged : JoiningStatus::kIterationLimit,
                summary.message + covariance_message);
}

}  // namespace srslam
