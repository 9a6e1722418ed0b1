#include "global/joining/submap_joining.hpp"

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
#include "global/graph/sim3_ceres.hpp"
#include "global/graph/disjoint_sets.hpp"

namespace srslam {
namespace {

using BaseBlock = std::array<double, kSim3AmbientSize>;
using LandmarkBlock = std::array<double, 3>;
using MatrixX7d = Eigen::Matrix<double, Eigen::Dynamic, 7>;
using RowMajorX8d = Eigen::Matrix<double, Eigen::Dynamic, 8, Eigen::RowMajor>;
using RowMajorX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

class SubmapJoiningCost final : public ceres::CostFunction {
 public:
  SubmapJoiningCost(const Submap& submap, const Eigen::MatrixXd& L, const Eigen::VectorXd& offset, bool with_next,
                    bool end_link, bool start_link, double handoff_log_scale_sigma)
      : num_features_(static_cast<Eigen::Index>(submap.features.size())),
        rows_(L.rows()),
        out_rows_(L.rows() + (with_next && handoff_log_scale_sigma > 0 ? 1 : 0)),
        scale_weight_(with_next && handoff_log_scale_sigma > 0 ? 1.0 / handoff_log_scale_sigma : 0.0),
        cols_(L.cols()),
        with_next_(with_next),
        end_link_(with_next && end_link),
        start_link_(start_link) {
    features_.reserve(3 * submap.features.size());
    for (const SubmapFeature& f : submap.features)
      features_.insert(features_.end(), f.position_base.data(), f.position_base.data() + 3);
    const Eigen::Vector3d& r = submap.end_pose_base.translation();
    std::copy(r.data(), r.data() + 3, end_position_.begin());
    const Eigen::Matrix3d& R = submap.end_pose_base.rotation().matrix();
    std::copy(R.data(), R.data() + 9, end_rotation_.begin());
    sqrt_information_.assign(L.data(), L.data() + L.size());
    offset_.assign(static_cast<std::size_t>(rows_), 0.0);
    if (offset.size() == rows_) offset_.assign(offset.data(), offset.data() + rows_);
    std::copy(submap.end_velocity.data(), submap.end_velocity.data() + 6, end_velocity_.begin());
    std::copy(submap.start_velocity.data(), submap.start_velocity.data() + 6, start_velocity_.begin());

    set_num_residuals(static_cast<int>(out_rows_));
    std::vector<int32_t>& sizes = *mutable_parameter_block_sizes();
    sizes.push_back(kSim3AmbientSize);
    if (with_next_) sizes.push_back(kSim3AmbientSize);
    if (end_link_) sizes.push_back(6);
    if (start_link_) sizes.push_back(6);
    sizes.insert(sizes.end(), static_cast<std::size_t>(num_features_), 3);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* x_i = parameters[0];
    if (!sim3_parameters_valid(x_i)) return false;
    const double* x_n = with_next_ ? parameters[1] : nullptr;
    if (with_next_ && !sim3_parameters_valid(x_n)) return false;
    const int end_block = with_next_ ? 2 : 1;
    const int start_block = end_block + (end_link_ ? 1 : 0);
    const int first_landmark = start_block + (start_link_ ? 1 : 0);
    const bool want_i = jacobians != nullptr && jacobians[0] != nullptr;
    const bool want_n = with_next_ && jacobians != nullptr && jacobians[1] != nullptr;
    const bool want_end = end_link_ && jacobians != nullptr && jacobians[end_block] != nullptr;
    const bool want_start = start_link_ && jacobians != nullptr && jacobians[start_block] != nullptr;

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

    // The hand-off velocities. A link variable u = [s·v | ω] holds the velocity in world units
    // (camera axes: the next base is the camera, so both submaps' camera frames have the same
    // axes at the hand-off), since the two submaps measure v in their own units: submap i sees
    // v = u_v/s_i. Residual [v̂ − u_v/s_i ; ω̂ − u_ω]; s_i·e^δσ moves it by +u_v/s_i·δσ.
    const double inv_s = T_i_inv.scale();
    Eigen::Matrix<double, 12, 6> J_u = Eigen::Matrix<double, 12, 6>::Zero();  // end rows, start rows
    Eigen::Index v_row = 3 * num_features_ + (with_next_ ? 6 : 0);
    for (int link = 0; link < 2; ++link) {
      const bool present = link == 0 ? end_link_ : start_link_;
      if (!present) continue;
      const double* u = parameters[link == 0 ? end_block : start_block];
      const std::array<double, 6>& vhat = link == 0 ? end_velocity_ : start_velocity_;
      if (!std::all_of(u, u + 6, [](double x) { return std::isfinite(x); })) return false;
      for (int a = 0; a < 3; ++a) {
        e(v_row + a) = vhat[a] - inv_s * u[a];
        e(v_row + 3 + a) = vhat[3 + a] - u[3 + a];
      }
      if (want_i)
        for (int a = 0; a < 3; ++a) J_i(v_row + a, 6) = inv_s * u[a];
      J_u.block<3, 3>(6 * link, 0) = -inv_s * Eigen::Matrix3d::Identity();
      J_u.block<3, 3>(6 * link + 3, 3) = -Eigen::Matrix3d::Identity();
      v_row += 6;
    }

    // The hand-off keeps the units: the next base is the camera, a rigid change of frame, so
    // the next submap's numbers are in this one's units and s_next/s_i = 1 is a fact, not an
    // estimate. One row w·log(s_i/s_next); Exp(δ) on either base moves log s by δσ.
    const bool scale_row = out_rows_ > rows_;
    double log_scale_ratio = 0.0;
    if (scale_row) log_scale_ratio = -std::log((T_i_inv * sim3_from_parameters(x_n)).scale());
    Eigen::Map<Eigen::VectorXd> whitened(residuals, out_rows_);
    whitened.head(rows_).noalias() = L * e;
    whitened.head(rows_) += Eigen::Map<const Eigen::VectorXd>(offset_.data(), rows_);
    if (scale_row) whitened(rows_) = scale_weight_ * log_scale_ratio;
    if (!whitened.allFinite()) return false;
    if (jacobians == nullptr) return true;

    Eigen::Matrix<double, 1, 7> scale_tangent = Eigen::Matrix<double, 1, 7>::Zero();
    scale_tangent(6) = scale_weight_;
    if (want_i) {
      Eigen::Map<RowMajorX8d> J(jacobians[0], out_rows_, 8);
      const Matrix78d M = sim3_minus_jacobian(x_i);
      J.topRows(rows_).noalias() = (L * J_i) * M;
      if (scale_row) J.row(rows_) = scale_tangent * M;
    }
    if (want_n) {
      Eigen::Map<RowMajorX8d> J(jacobians[1], out_rows_, 8);
      const Matrix78d M = sim3_minus_jacobian(x_n);
      J.topRows(rows_).noalias() = (L.middleCols<6>(3 * num_features_) * J_n_pose) * M;
      if (scale_row) J.row(rows_) = -scale_tangent * M;
    }
    {
      Eigen::Index col = 3 * num_features_ + (with_next_ ? 6 : 0);
      if (end_link_) {
        if (want_end) {
          Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>> J(jacobians[end_block], out_rows_, 6);
          J.setZero();
          J.topRows(rows_).noalias() = L.middleCols<6>(col) * J_u.topRows<6>();
        }
        col += 6;
      }
      if (want_start) {
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>> J(jacobians[start_block], out_rows_, 6);
        J.setZero();
        J.topRows(rows_).noalias() = L.middleCols<6>(col) * J_u.bottomRows<6>();
      }
    }
    // ∂e_j/∂X_j = −s_i⁻¹·R_iᵀ, the linear part of T_i⁻¹; only feature j's columns of L see it.
    const Eigen::Matrix3d A = T_i_inv.scale() * T_i_inv.rotation().matrix();
    for (Eigen::Index j = 0; j < num_features_; ++j) {
      if (jacobians[first_landmark + j] == nullptr) continue;
      Eigen::Map<RowMajorX3d> J(jacobians[first_landmark + j], out_rows_, 3);
      J.setZero();
      J.topRows(rows_).noalias() = -L.middleCols<3>(3 * j) * A;
    }
    return true;
  }

 private:
  // Plain arrays only: the object lives behind Ceres, compiled with other flags.
  std::vector<double> features_;          // X̂, 3 per feature
  std::array<double, 3> end_position_{};  // r̂
  std::array<double, 9> end_rotation_{};  // R̂, column-major
  std::vector<double> sqrt_information_;  // rows × cols, column-major
  std::vector<double> offset_;            // R·(μ_lik − μ_post), one per row
  std::array<double, 6> end_velocity_{}, start_velocity_{};  // v̂, ω̂
  Eigen::Index num_features_, rows_, out_rows_;
  double scale_weight_;  // 1/σ of the hand-off's log-scale row (0: no row)
  Eigen::Index cols_;
  bool with_next_, end_link_, start_link_;
};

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
  if (!std::isfinite(o.handoff_log_scale_sigma)) return bad("handoff_log_scale_sigma must be finite");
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

Eigen::MatrixXd marginalise_columns(const Eigen::MatrixXd& R, const std::vector<bool>& keep) {
  if (static_cast<Eigen::Index>(keep.size()) != R.cols() || !R.allFinite()) return Eigen::MatrixXd();
  std::vector<Eigen::Index> kept, gone;
  for (Eigen::Index c = 0; c < R.cols(); ++c) (keep[static_cast<std::size_t>(c)] ? kept : gone).push_back(c);
  const Eigen::Index nk = static_cast<Eigen::Index>(kept.size()), ng = static_cast<Eigen::Index>(gone.size());
  if (R.rows() == 0 || nk == 0) return Eigen::MatrixXd(0, nk);
  Eigen::MatrixXd B(R.rows(), nk), G(R.rows(), ng);
  for (Eigen::Index j = 0; j < nk; ++j) B.col(j) = R.col(kept[static_cast<std::size_t>(j)]);
  if (ng == 0) return R;  // nothing to marginalise: the record's factor as it is
  for (Eigen::Index j = 0; j < ng; ++j) G.col(j) = R.col(gone[static_cast<std::size_t>(j)]);
  // The pivoted QR decides the marginalised block's rank: for a singular one the complement uses
  // the pseudo-inverse, i.e. only the directions that carry information absorb anything.
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(G);
  const Eigen::Index k = qr.rank();
  B.applyOnTheLeft(qr.householderQ().transpose());
  return upper_factor(B.bottomRows(R.rows() - k));
}

Eigen::MatrixXd marginalise_end_pose(const Eigen::MatrixXd& sqrt_information, long num_features) {
  const Eigen::MatrixXd& R = sqrt_information;
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(num_features);
  if (num_features < 0 || R.cols() != f + 6 || !R.allFinite()) return Eigen::MatrixXd();
  std::vector<bool> keep(static_cast<std::size_t>(f + 6), true);
  for (Eigen::Index c = f; c < f + 6; ++c) keep[static_cast<std::size_t>(c)] = false;
  return marginalise_columns(R, keep);
}

Eigen::MatrixXd joining_factor(const Submap& s, bool with_next, bool end_link, bool start_link,
                               Eigen::VectorXd* offset) {
  const Eigen::Index f = 3 * static_cast<Eigen::Index>(s.features.size());
  const Eigen::Index n = s.exported_columns();
  if (offset != nullptr) *offset = Eigen::VectorXd();
  if (s.sqrt_information.cols() != n) return Eigen::MatrixXd();
  // The offset rides along as one more kept column: marginalising [R | b] transforms both alike.
  Eigen::MatrixXd Rb(s.sqrt_information.rows(), n + 1);
  Rb.leftCols(n) = s.sqrt_information;
  Rb.col(n).setZero();
  if (s.sqrt_information_offset.size() == s.sqrt_information.rows()) Rb.col(n) = s.sqrt_information_offset;
  std::vector<bool> keep(static_cast<std::size_t>(n + 1), true);
  const auto drop = [&](Eigen::Index from, Eigen::Index count) {
    for (Eigen::Index c = from; c < from + count; ++c) keep[static_cast<std::size_t>(c)] = false;
  };
  Eigen::Index c = f;
  if (!with_next) drop(c, 6);
  c += 6;
  if (s.exports_end_velocity) {
    if (!(with_next && end_link)) drop(c, 6);
    c += 6;
  }
  if (s.exports_start_velocity && !start_link) drop(c, 6);
  const Eigen::MatrixXd M = marginalise_columns(Rb, keep);
  if (M.cols() == 0) return Eigen::MatrixXd();
  const Eigen::Index kept = M.cols() - 1;
  // A row past the kept columns holds only the offset: a constant of the cost, dropped.
  const Eigen::Index rows = std::min(M.rows(), kept);
  if (offset != nullptr) *offset = M.col(kept).head(rows);
  return M.topLeftCorner(rows, kept);
}

ceres::CostFunction* make_submap_joining_cost(const Submap& submap, const Eigen::MatrixXd& sqrt_information,
                                              bool with_next, bool end_link, bool start_link,
                                              double handoff_log_scale_sigma, const Eigen::VectorXd& offset) {
  return new SubmapJoiningCost(submap, sqrt_information, offset, with_next, end_link, start_link,
                               handoff_log_scale_sigma);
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

  // Velocity links: the end velocity of k and the start velocity of next[k] are one variable
  // when both records export them; otherwise each side's velocity columns are marginalised.
  std::vector<bool> end_link(used.size(), false), start_link(used.size(), false);
  for (std::size_t k = 0; k < used.size(); ++k)
    if (next[k] != kNone && used[k]->exports_end_velocity && used[next[k]]->exports_start_velocity) {
      end_link[k] = true;
      start_link[next[k]] = true;
      ++result.velocity_links;
    }
  std::vector<std::size_t> previous(used.size(), kNone);
  for (std::size_t k = 0; k < used.size(); ++k)
    if (end_link[k]) previous[next[k]] = k;
  // The link variable of k → next[k], in world units: [s_k·v̂_end | ω̂_end] from the initial base.
  std::vector<std::array<double, 6>> velocity(used.size());
  for (std::size_t k = 0; k < used.size(); ++k) {
    const double s_k = sim3_from_parameters(bases[k].data()).scale();
    for (int a = 0; a < 3; ++a) {
      velocity[k][a] = s_k * used[k]->end_velocity(a);
      velocity[k][3 + a] = used[k]->end_velocity(3 + a);
    }
  }

  // The factor each submap contributes; an empty one contributes nothing.
  std::vector<Eigen::MatrixXd> factors(used.size());
  std::vector<Eigen::VectorXd> offsets(used.size());
  for (std::size_t k = 0; k < used.size(); ++k)
    factors[k] = joining_factor(*used[k], next[k] != kNone, end_link[k], start_link[k], &offsets[k]);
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
  const std::vector<std::array<double, 6>> initial_velocity_blocks = velocity;
  const auto publish = [&]() {
    // A base that cannot move is returned exactly as given, not through its quaternion.
    const bool all_held = options.base_freedom == BaseFreedom::kConstant;
    for (std::size_t k = 0; k < used.size(); ++k)
      result.bases[used[k]->id] = in_problem[k] && !fixed[k] && !all_held ? sim3_from_parameters(bases[k].data())
                                                                          : initial_bases.at(used[k]->id);
    for (std::size_t l = 0; l < landmarks.size(); ++l)
      result.landmarks[landmark_ids[l]] = Eigen::Vector3d(landmarks[l][0], landmarks[l][1], landmarks[l][2]);
    for (std::size_t k = 0; k < used.size(); ++k)
      if (end_link[k]) result.link_velocities[used[k]->id] = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(velocity[k].data());
  };

  // With the scales held (kTranslation, kConstant) the hand-off's scale row is a constant: left out.
  const double scale_row_sigma = options.base_freedom == BaseFreedom::kSim3 ? options.handoff_log_scale_sigma : 0.0;
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<std::pair<long, ceres::ResidualBlockId>> residual_ids;
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (!contributes(k)) continue;
    const bool with_next = next[k] != kNone;
    std::vector<double*> blocks{bases[k].data()};
    if (with_next) blocks.push_back(bases[next[k]].data());
    if (end_link[k]) blocks.push_back(velocity[k].data());
    if (start_link[k]) blocks.push_back(velocity[previous[k]].data());
    for (const SubmapFeature& f : used[k]->features) blocks.push_back(landmarks[landmark_index.at(f.id)].data());
    residual_ids.emplace_back(
        used[k]->id, problem.AddResidualBlock(
                         make_submap_joining_cost(*used[k], factors[k], with_next, end_link[k], start_link[k],
                                                  scale_row_sigma, offsets[k]),
                         nullptr, blocks));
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
    velocity = initial_velocity_blocks;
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
