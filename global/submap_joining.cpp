#include "global/submap_joining.hpp"

#include <ceres/covariance.h>
#include <ceres/manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <set>

#include <Eigen/Householder>
#include <Eigen/QR>

#include "common/so3.hpp"
#include "global/sim3_ceres.hpp"
#include "global/disjoint_sets.hpp"

namespace srslam {
namespace {

using BaseBlock = std::array<double, kSim3AmbientSize>;
using LandmarkBlock = std::array<double, 3>;
using MatrixX7d = Eigen::Matrix<double, Eigen::Dynamic, 7>;
using RowMajorX8d = Eigen::Matrix<double, Eigen::Dynamic, 8, Eigen::RowMajor>;
using RowMajorX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

class SubmapJoiningCost final : public ceres::CostFunction {
 public:
  SubmapJoiningCost(const Submap& submap, const Eigen::MatrixXd& L, bool with_next)
      : num_features_(static_cast<Eigen::Index>(submap.features.size())),
        rows_(L.rows()),
        cols_(L.cols()),
        with_next_(with_next) {
    features_.reserve(3 * submap.features.size());
    for (const SubmapFeature& f : submap.features)
      features_.insert(features_.end(), f.position_base.data(), f.position_base.data() + 3);
    const Eigen::Vector3d& r = submap.end_pose_base.translation();
    std::copy(r.data(), r.data() + 3, end_position_.begin());
    const Eigen::Matrix3d& R = submap.end_pose_base.rotation().matrix();
    std::copy(R.data(), R.data() + 9, end_rotation_.begin());
    sqrt_information_.assign(L.data(), L.data() + L.size());

    set_num_residuals(static_cast<int>(rows_));
    std::vector<int32_t>& sizes = *mutable_parameter_block_sizes();
    sizes.push_back(kSim3AmbientSize);
    if (with_next_) sizes.push_back(kSim3AmbientSize);
    sizes.insert(sizes.end(), static_cast<std::size_t>(num_features_), 3);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* x_i = parameters[0];
    if (!sim3_parameters_valid(x_i)) return false;
    const double* x_n = with_next_ ? parameters[1] : nullptr;
    if (with_next_ && !sim3_parameters_valid(x_n)) return false;
    const int first_landmark = with_next_ ? 2 : 1;
    const bool want_i = jacobians != nullptr && jacobians[0] != nullptr;
    const bool want_n = with_next_ && jacobians != nullptr && jacobians[1] != nullptr;

    const Sim3 T_i_inv = sim3_from_parameters(x_i).inverse();
    const Eigen::Map<const Eigen::MatrixXd> L(sqrt_information_.data(), rows_, cols_);
    Eigen::VectorXd e(cols_);
    // ∂e/∂δ_i for the right perturbation T_i·Exp(δ_i): (T_i·Exp(δ))⁻¹·p = Exp(−δ)·h with
    // h = T_i⁻¹·p, ≈ h − δρ − δφ×h − δσ·h, so "estimate minus model" moves by [I, −[h]×, h].
    MatrixX7d J_i;
    if (want_i) J_i.setZero(cols_, 7);
    const auto base_rows = [&](Eigen::Index row, const Eigen::Vector3d& h) {
      J_i.block<3, 3>(row, 0).setIdentity();
      J_i.block<3, 3>(row, 3) = -SO3::hat(h);
      J_i.block<3, 1>(row, 6) = h;
    };

    for (Eigen::Index j = 0; j < num_features_; ++j) {
      const Eigen::Map<const Eigen::Vector3d> X(parameters[first_landmark + j]);
      if (!X.allFinite()) return false;
      const Eigen::Vector3d h = T_i_inv * Eigen::Vector3d(X);
      e.segment<3>(3 * j) = Eigen::Map<const Eigen::Vector3d>(&features_[3 * j]) - h;
      if (want_i) base_rows(3 * j, h);
    }

    Eigen::Matrix<double, 6, 7> J_n_pose = Eigen::Matrix<double, 6, 7>::Zero();
    if (with_next_) {
      const Eigen::Index p = 3 * num_features_;
      // T_rel = T_i⁻¹·T_next; its translation is the next origin in base i's units and its
      // rotation R_iᵀR_next. Its scale s_next/s_i is not what the rigid end pose measures
      // (see the header), so it is not used.
      const Sim3 T_rel = T_i_inv * sim3_from_parameters(x_n);
      const Eigen::Vector3d& r_h = T_rel.translation();
      const Eigen::Map<const Eigen::Matrix3d> R_hat(end_rotation_.data());
      const Eigen::Matrix3d E = T_rel.rotation().matrix().transpose() * R_hat;  // R_hᵀ·R̂
      const Eigen::Vector3d phi = SO3(E).log();
      e.segment<3>(p) = Eigen::Map<const Eigen::Vector3d>(end_position_.data()) - r_h;
      e.segment<3>(p + 3) = phi;
      const Eigen::Matrix3d Jr_inv = so3_right_jacobian_inverse(phi);
      if (want_i) {
        // r_h = T_i⁻¹·t_next, a point like any landmark. R_i·Exp(φ) turns R_hᵀ into
        // R_hᵀ·Exp(φ), so E becomes E·Exp(R̂ᵀφ); Log then goes through Jr⁻¹.
        base_rows(p, r_h);
        J_i.block<3, 3>(p + 3, 3) = Jr_inv * R_hat.transpose();
      }
      if (want_n) {
        // t_next moves by s_next·R_next·δρ, seen from base i as s_rel·R_rel·δρ; R_next·Exp(φ)
        // gives Exp(−φ)·E = E·Exp(−Eᵀφ).
        J_n_pose.block<3, 3>(0, 0) = -T_rel.scale() * T_rel.rotation().matrix();
        J_n_pose.block<3, 3>(3, 3) = -Jr_inv * E.transpose();
      }
    }

    Eigen::Map<Eigen::VectorXd> whitened(residuals, rows_);
    whitened.noalias() = L * e;
    if (!whitened.allFinite()) return false;
    if (jacobians == nullptr) return true;

    if (want_i) {
      Eigen::Map<RowMajorX8d> J(jacobians[0], rows_, 8);
      J.noalias() = (L * J_i) * sim3_minus_jacobian(x_i);
    }
    if (want_n) {
      Eigen::Map<RowMajorX8d> J(jacobians[1], rows_, 8);
      J.noalias() = (L.rightCols<6>() * J_n_pose) * sim3_minus_jacobian(x_n);
    }
    // ∂e_j/∂X_j = −s_i⁻¹·R_iᵀ, the linear part of T_i⁻¹; only feature j's columns of L see it.
    const Eigen::Matrix3d A = T_i_inv.scale() * T_i_inv.rotation().matrix();
    for (Eigen::Index j = 0; j < num_features_; ++j) {
      if (jacobians[first_landmark + j] == nullptr) continue;
      Eigen::Map<RowMajorX3d> J(jacobians[first_landmark + j], rows_, 3);
      J.noalias() = -L.middleCols<3>(3 * j) * A;
    }
    return true;
  }

 private:
  // Plain arrays only: the object lives behind Ceres, compiled with other flags.
  std::vector<double> features_;          // X̂, 3 per feature
  std::array<double, 3> end_position_{};  // r̂
  std::array<double, 9> end_rotation_{};  // R̂, column-major
  std::vector<double> sqrt_information_;  // rows × cols, column-major
  Eigen::Index num_features_, rows_, cols_;
  bool with_next_;
};

// What the record must satisfy to enter the problem at all.
bool submap_usable(const Submap& s) {
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(s.features.size());
  if (s.sqrt_information.cols() != f + 6 || !s.sqrt_information.allFinite()) return false;
  if (!s.end_pose_base.translation().allFinite() || !s.end_pose_base.rotation().matrix().allFinite())
    return false;
  std::set<long> ids;
  for (const SubmapFeature& feature : s.features)
    if (!feature.position_base.allFinite() || !ids.insert(feature.id).second) return false;
  return true;
}

// Rows ≤ columns, upper: a QR of C keeps CᵀC and drops rows that can only be zero.
Eigen::MatrixXd upper_factor(const Eigen::MatrixXd& C) {
  if (C.rows() == 0 || C.cols() == 0) return Eigen::MatrixXd(0, C.cols());
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(C);
  const Eigen::Index r = std::min(C.rows(), C.cols());
  return qr.matrixQR().topRows(r).triangularView<Eigen::Upper>();
}

bool check_options(const JoiningOptions& o, std::string* why) {
  const auto bad = [&](const char* text) {
    *why = text;
    return false;
  };
  if (o.solver.max_iterations < 0) return bad("max_iterations must be ≥ 0");
  if (o.solver.threads < 1) return bad("threads must be ≥ 1");
  for (const double t : {o.function_tolerance, o.parameter_tolerance, o.gradient_tolerance})
    if (!(t >= 0.0) || !std::isfinite(t)) return bad("tolerances must be finite and ≥ 0");
  return true;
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

Eigen::MatrixXd marginalise_end_pose(const Eigen::MatrixXd& sqrt_information, long num_features) {
  const Eigen::MatrixXd& R = sqrt_information;
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(num_features);
  if (num_features < 0 || R.cols() != f + 6 || !R.allFinite()) return Eigen::MatrixXd();
  if (R.rows() == 0 || f == 0) return Eigen::MatrixXd(0, f);
  // The pivoted QR decides the pose block's rank: for a singular one the complement uses the
  // pseudo-inverse, i.e. only the pose directions that carry information absorb anything.
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(R.rightCols(6));
  const Eigen::Index k = qr.rank();
  Eigen::MatrixXd B = R.leftCols(f);
  B.applyOnTheLeft(qr.householderQ().transpose());
  return upper_factor(B.bottomRows(R.rows() - k));
}

ceres::CostFunction* make_submap_joining_cost(const Submap& submap, const Eigen::MatrixXd& sqrt_information,
                                              bool with_next) {
  return new SubmapJoiningCost(submap, sqrt_information, with_next);
}

JoiningResult join_submaps(const std::vector<Submap>& submaps, const std::map<long, Sim3>& initial_bases,
                           const std::map<long, Eigen::Vector3d>& initial_landmarks,
                           const JoiningOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  JoiningResult result;
  const auto finish = [&](JoiningStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    result.solve_time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
    return result;
  };

  std::string why;
  if (!check_options(options, &why)) return finish(JoiningStatus::kInvalidInput, why);
  ceres::Solver::Options solver_options = make_sparse_cholesky_options(options.solver);
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  if (!solver_options.IsValid(&why)) return finish(JoiningStatus::kInvalidInput, why);

  // Usable submaps, input order; their bases as blocks.
  std::vector<const Submap*> used;
  std::vector<BaseBlock> bases;
  std::map<long, std::size_t> index_of;  // submap id → index into `used`
  for (const Submap& s : submaps) {
    const auto base = initial_bases.find(s.id);
    BaseBlock block{};
    if (base != initial_bases.end()) sim3_to_parameters(base->second, block.data());
    if (base == initial_bases.end() || !sim3_parameters_valid(block.data()) || index_of.count(s.id) != 0 ||
        !submap_usable(s)) {
      result.skipped_submap_ids.push_back(s.id);
      continue;
    }
    index_of.emplace(s.id, used.size());
    used.push_back(&s);
    bases.push_back(block);
  }
  if (used.empty()) return finish(JoiningStatus::kInvalidInput, "no usable submap");

  // Odometry links: next[p] is the first submap (input order) naming p as previous_id.
  constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  std::vector<std::size_t> next(used.size(), kNone);
  for (std::size_t k = 0; k < used.size(); ++k) {
    const auto p = index_of.find(used[k]->previous_id);
    if (used[k]->previous_id < 0 || p == index_of.end() || p->second == k) continue;
    if (next[p->second] == kNone)
      next[p->second] = k;
    else
      ++result.ambiguous_links;
  }

  // The factor each submap contributes; an empty one contributes nothing.
  std::vector<Eigen::MatrixXd> factors(used.size());
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (next[k] != kNone) {
      factors[k] = used[k]->sqrt_information;
    } else {
      factors[k] = marginalise_end_pose(used[k]->sqrt_information, static_cast<long>(used[k]->features.size()));
    }
  }
  const auto contributes = [&](std::size_t k) { return factors[k].rows() > 0; };

  // Landmarks of the contributing submaps, id order; the first holder (input order) both
  // initialises a missing one and links the submaps that share it into one gauge part.
  std::map<long, std::size_t> landmark_index;  // feature id → landmark index, ids ascending
  for (std::size_t k = 0; k < used.size(); ++k)
    if (contributes(k))
      for (const SubmapFeature& f : used[k]->features) landmark_index.emplace(f.id, 0);
  std::vector<long> landmark_ids;
  for (auto& [id, index] : landmark_index) {
    index = landmark_ids.size();
    landmark_ids.push_back(id);
  }
  std::vector<LandmarkBlock> landmarks(landmark_ids.size());
  std::vector<std::size_t> first_holder(landmark_ids.size(), kNone);
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!contributes(k)) continue;
    for (const SubmapFeature& f : used[k]->features) {
      const std::size_t l = landmark_index.at(f.id);
      if (first_holder[l] != kNone) continue;
      first_holder[l] = k;
      const auto given = initial_landmarks.find(f.id);
      Eigen::Vector3d X;
      if (given != initial_landmarks.end() && given->second.allFinite()) {
        X = given->second;
      } else {
        X = sim3_from_parameters(bases[k].data()) * f.position_base;
        ++result.landmarks_initialised_from_submap;
      }
      std::copy(X.data(), X.data() + 3, landmarks[l].begin());
    }
  }

  // Gauge parts: bases tied by an end pose or a shared landmark.
  DisjointSets parts(used.size());
  std::vector<bool> in_problem(used.size(), false);
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!contributes(k)) continue;
    in_problem[k] = true;
    if (next[k] != kNone) {
      parts.join(k, next[k]);
      in_problem[next[k]] = true;
    }
    for (const SubmapFeature& f : used[k]->features) parts.join(k, first_holder[landmark_index.at(f.id)]);
  }
  std::vector<std::size_t> gauge_of_part(used.size(), kNone);  // per root
  if (options.fixed_base) {
    const auto chosen = index_of.find(*options.fixed_base);
    if (chosen != index_of.end() && in_problem[chosen->second])
      gauge_of_part[parts.find(chosen->second)] = chosen->second;
  }
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!in_problem[k]) continue;
    std::size_t& g = gauge_of_part[parts.find(k)];
    const bool chosen = options.fixed_base && g != kNone && used[g]->id == *options.fixed_base;
    if (g == kNone || (!chosen && used[k]->id < used[g]->id)) g = k;
  }
  std::vector<bool> fixed(used.size(), false);
  for (const std::size_t g : gauge_of_part)
    if (g != kNone) fixed[g] = true;

  const std::vector<BaseBlock> initial_base_blocks = bases;
  const std::vector<LandmarkBlock> initial_landmark_blocks = landmarks;
  const auto publish = [&]() {
    // A base that cannot move is returned exactly as given, not through its quaternion.
    const bool all_held = options.base_freedom == BaseFreedom::kConstant;
    for (std::size_t k = 0; k < used.size(); ++k)
      result.bases[used[k]->id] = in_problem[k] && !fixed[k] && !all_held ? sim3_from_parameters(bases[k].data())
                                                                          : initial_bases.at(used[k]->id);
    for (std::size_t l = 0; l < landmarks.size(); ++l)
      result.landmarks[landmark_ids[l]] = Eigen::Vector3d(landmarks[l][0], landmarks[l][1], landmarks[l][2]);
  };

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<std::pair<long, ceres::ResidualBlockId>> residual_ids;
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!contributes(k)) continue;
    const bool with_next = next[k] != kNone;
    std::vector<double*> blocks{bases[k].data()};
    if (with_next) blocks.push_back(bases[next[k]].data());
    for (const SubmapFeature& f : used[k]->features) blocks.push_back(landmarks[landmark_index.at(f.id)].data());
    residual_ids.emplace_back(
        used[k]->id,
        problem.AddResidualBlock(make_submap_joining_cost(*used[k], factors[k], with_next), nullptr, blocks));
    ++(with_next ? result.submaps_with_end_pose : result.submaps_marginalised);
  }
  if (residual_ids.empty()) {
    publish();
    return finish(JoiningStatus::kConverged, "no submap carries information: nothing to join");
  }

  Sim3Manifold sim3_manifold;
  // [t | q, s]: only the translation moves. The cost's ambient t-columns are exact
  // derivatives (a change Δ of t is the tangent step ρ = Rᵀ·Δ/s), so Euclidean steps are right.
  ceres::SubsetManifold translation_only(kSim3AmbientSize, {3, 4, 5, 6, 7});
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!in_problem[k]) continue;
    if (fixed[k]) result.fixed_base_ids.push_back(used[k]->id);
    if (fixed[k] || options.base_freedom == BaseFreedom::kConstant) {
      problem.SetParameterBlockConstant(bases[k].data());
    } else if (options.base_freedom == BaseFreedom::kTranslation) {
      problem.SetManifold(bases[k].data(), &translation_only);
    } else {
      problem.SetManifold(bases[k].data(), &sim3_manifold);
    }
  }

  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  result.iterations = std::max(0, static_cast<int>(summary.iterations.size()) - 1);
  if (!summary.IsSolutionUsable()) {
    bases = initial_base_blocks;
    landmarks = initial_landmark_blocks;
    publish();
    return finish(JoiningStatus::kSolverFailure, summary.message);
  }
  publish();

  for (const auto& [id, rid] : residual_ids) {
    double cost = 0.0;
    if (problem.EvaluateResidualBlock(rid, false, &cost, nullptr, nullptr)) result.submap_chi2[id] = 2.0 * cost;
  }

  std::string covariance_message;
  if (options.compute_landmark_covariances && !landmarks.empty()) {
    ceres::Covariance::Options cov_options;
    cov_options.algorithm_type = ceres::SPARSE_QR;
    cov_options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    cov_options.num_threads = options.solver.threads;
    ceres::Covariance covariance(cov_options);
    std::vector<std::pair<const double*, const double*>> pairs;
    for (const LandmarkBlock& b : landmarks) pairs.emplace_back(b.data(), b.data());
    result.covariances_computed = covariance.Compute(pairs, &problem);
    if (result.covariances_computed) {
      for (std::size_t l = 0; l < landmarks.size(); ++l) {
        Eigen::Matrix<double, 3, 3, Eigen::RowMajor> C;
        covariance.GetCovarianceBlock(landmarks[l].data(), landmarks[l].data(), C.data());
        result.landmark_covariances[landmark_ids[l]] = C;
      }
    } else {
      covariance_message = "; landmark covariances not computable (rank-deficient Jacobian)";
    }
  }

  const bool converged = summary.termination_type == ceres::CONVERGENCE;
  return finish(converged ? JoiningStatus::kConverged : JoiningStatus::kIterationLimit,
                summary.message + covariance_message);
}

}  // namespace srslam
