#include "global/joining/submap_joining_cost.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "common/sim3.hpp"
#include "common/so3.hpp"
#include "global/graph/sim3_ceres.hpp"

namespace srslam {
namespace {

using MatrixX7d = Eigen::Matrix<double, Eigen::Dynamic, 7>;
using RowMajorX8d = Eigen::Matrix<double, Eigen::Dynamic, 8, Eigen::RowMajor>;
using RowMajorX6d = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>;
using RowMajorX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// ∂e/∂δ_i of the three rows of a point h = T_i⁻¹·p, for the right perturbation T_i·Exp(δ_i):
// (T_i·Exp(δ))⁻¹·p = Exp(−δ)·h ≈ h − δρ − δφ×h − δσ·h, so "estimate minus model" moves by
// [I, −[h]×, h].
void set_base_rows(MatrixX7d& J_i, Eigen::Index row, const Eigen::Vector3d& h) {
  J_i.block<3, 3>(row, 0).setIdentity();
  J_i.block<3, 3>(row, 3) = -SO3::hat(h);
  J_i.block<3, 1>(row, 6) = h;
}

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
    const Blocks b = blocks(parameters, jacobians);
    if (!sim3_parameters_valid(b.base)) return false;
    if (with_next_ && !sim3_parameters_valid(b.next)) return false;
    const Sim3 T_i_inv = sim3_from_parameters(b.base).inverse();
    Error err;
    err.e.resize(cols_);
    if (b.want_base) err.J_i.setZero(cols_, 7);
    if (!feature_errors(parameters, b, T_i_inv, &err)) return false;
    if (with_next_) end_pose_errors(b, T_i_inv, &err);
    if (!velocity_errors(parameters, b, T_i_inv, &err)) return false;
    if (!whiten(b, T_i_inv, err.e, residuals)) return false;
    if (jacobians == nullptr) return true;
    base_jacobians(b, err, jacobians);
    velocity_jacobians(b, err, jacobians);
    landmark_jacobians(b, T_i_inv, jacobians);
    return true;
  }

 private:
  // Where each parameter block sits and which Jacobians Ceres asked for.
  struct Blocks {
    const double* base = nullptr;  // x_i
    const double* next = nullptr;  // x_next, only with_next_
    int end_velocity = 0, start_velocity = 0, first_landmark = 0;  // block indices
    bool want_base = false, want_next = false, want_end = false, want_start = false;
  };
  // The unwhitened error and the parts of its derivatives that depend on the estimates.
  struct Error {
    Eigen::VectorXd e;  // cols_
    MatrixX7d J_i;      // ∂e/∂δ_i, cols_ × 7 when asked for
    Eigen::Matrix<double, 6, 7> J_n_pose = Eigen::Matrix<double, 6, 7>::Zero();  // end-pose rows by δ_next
    Eigen::Matrix<double, 12, 6> J_u = Eigen::Matrix<double, 12, 6>::Zero();     // end rows, start rows
  };

  Eigen::Map<const Eigen::MatrixXd> L() const {
    return Eigen::Map<const Eigen::MatrixXd>(sqrt_information_.data(), rows_, cols_);
  }
  bool has_scale_row() const { return out_rows_ > rows_; }

  Blocks blocks(double const* const* parameters, double** jacobians) const {
    Blocks b;
    b.base = parameters[0];
    b.next = with_next_ ? parameters[1] : nullptr;
    b.end_velocity = with_next_ ? 2 : 1;
    b.start_velocity = b.end_velocity + (end_link_ ? 1 : 0);
    b.first_landmark = b.start_velocity + (start_link_ ? 1 : 0);
    b.want_base = jacobians != nullptr && jacobians[0] != nullptr;
    b.want_next = with_next_ && jacobians != nullptr && jacobians[1] != nullptr;
    b.want_end = end_link_ && jacobians != nullptr && jacobians[b.end_velocity] != nullptr;
    b.want_start = start_link_ && jacobians != nullptr && jacobians[b.start_velocity] != nullptr;
    return b;
  }

  bool feature_errors(double const* const* parameters, const Blocks& b, const Sim3& T_i_inv, Error* err) const {
    for (Eigen::Index j = 0; j < num_features_; ++j) {
      const Eigen::Map<const Eigen::Vector3d> X(parameters[b.first_landmark + j]);
      if (!X.allFinite()) return false;
      const Eigen::Vector3d h = T_i_inv * Eigen::Vector3d(X);
      err->e.segment<3>(3 * j) = Eigen::Map<const Eigen::Vector3d>(&features_[3 * j]) - h;
      if (b.want_base) set_base_rows(err->J_i, 3 * j, h);
    }
    return true;
  }

  void end_pose_errors(const Blocks& b, const Sim3& T_i_inv, Error* err) const {
    const Eigen::Index p = 3 * num_features_;
    // T_rel = T_i⁻¹·T_next; its translation is the next origin in base i's units and its
    // rotation R_iᵀR_next. Its scale s_next/s_i is not what the rigid end pose measures
    // (see the header), so it is not used.
    const Sim3 T_rel = T_i_inv * sim3_from_parameters(b.next);
    const Eigen::Vector3d& r_h = T_rel.translation();
    const Eigen::Map<const Eigen::Matrix3d> R_hat(end_rotation_.data());
    const Eigen::Matrix3d E = T_rel.rotation().matrix().transpose() * R_hat;  // R_hᵀ·R̂
    const Eigen::Vector3d phi = SO3(E).log();
    err->e.segment<3>(p) = Eigen::Map<const Eigen::Vector3d>(end_position_.data()) - r_h;
    err->e.segment<3>(p + 3) = phi;
    const Eigen::Matrix3d Jr_inv = so3_right_jacobian_inverse(phi);
    if (b.want_base) {
      // r_h = T_i⁻¹·t_next, a point like any landmark. R_i·Exp(φ) turns R_hᵀ into
      // R_hᵀ·Exp(φ), so E becomes E·Exp(R̂ᵀφ); Log then goes through Jr⁻¹.
      set_base_rows(err->J_i, p, r_h);
      err->J_i.block<3, 3>(p + 3, 3) = Jr_inv * R_hat.transpose();
    }
    if (b.want_next) {
      // t_next moves by s_next·R_next·δρ, seen from base i as s_rel·R_rel·δρ; R_next·Exp(φ)
      // gives Exp(−φ)·E = E·Exp(−Eᵀφ).
      err->J_n_pose.block<3, 3>(0, 0) = -T_rel.scale() * T_rel.rotation().matrix();
      err->J_n_pose.block<3, 3>(3, 3) = -Jr_inv * E.transpose();
    }
  }

  // The hand-off velocities. A link variable u = [s·v | ω] holds the velocity in world units
  // (camera axes: the next base is the camera, so both submaps' camera frames have the same
  // axes at the hand-off), since the two submaps measure v in their own units: submap i sees
  // v = u_v/s_i. Residual [v̂ − u_v/s_i ; ω̂ − u_ω]; s_i·e^δσ moves it by +u_v/s_i·δσ.
  bool velocity_errors(double const* const* parameters, const Blocks& b, const Sim3& T_i_inv, Error* err) const {
    const double inv_s = T_i_inv.scale();
    Eigen::Index v_row = 3 * num_features_ + (with_next_ ? 6 : 0);
    for (int link = 0; link < 2; ++link) {
      const bool present = link == 0 ? end_link_ : start_link_;
      if (!present) continue;
      const double* u = parameters[link == 0 ? b.end_velocity : b.start_velocity];
      const std::array<double, 6>& vhat = link == 0 ? end_velocity_ : start_velocity_;
      if (!std::all_of(u, u + 6, [](double x) { return std::isfinite(x); })) return false;
      for (int a = 0; a < 3; ++a) {
        err->e(v_row + a) = vhat[a] - inv_s * u[a];
        err->e(v_row + 3 + a) = vhat[3 + a] - u[3 + a];
      }
      if (b.want_base)
        for (int a = 0; a < 3; ++a) err->J_i(v_row + a, 6) = inv_s * u[a];
      err->J_u.block<3, 3>(6 * link, 0) = -inv_s * Eigen::Matrix3d::Identity();
      err->J_u.block<3, 3>(6 * link + 3, 3) = -Eigen::Matrix3d::Identity();
      v_row += 6;
    }
    return true;
  }

  // R·e + b, and the hand-off's scale row. The hand-off keeps the units: the next base is the
  // camera, a rigid change of frame, so the next submap's numbers are in this one's units and
  // s_next/s_i = 1 is a fact, not an estimate. One row w·log(s_i/s_next); Exp(δ) on either base
  // moves log s by δσ.
  bool whiten(const Blocks& b, const Sim3& T_i_inv, const Eigen::VectorXd& e, double* residuals) const {
    const bool scale_row = has_scale_row();
    double log_scale_ratio = 0.0;
    if (scale_row) log_scale_ratio = -std::log((T_i_inv * sim3_from_parameters(b.next)).scale());
    Eigen::Map<Eigen::VectorXd> whitened(residuals, out_rows_);
    whitened.head(rows_).noalias() = L() * e;
    whitened.head(rows_) += Eigen::Map<const Eigen::VectorXd>(offset_.data(), rows_);
    if (scale_row) whitened(rows_) = scale_weight_ * log_scale_ratio;
    return whitened.allFinite();
  }

  void base_jacobians(const Blocks& b, const Error& err, double** jacobians) const {
    const bool scale_row = has_scale_row();
    Eigen::Matrix<double, 1, 7> scale_tangent = Eigen::Matrix<double, 1, 7>::Zero();
    scale_tangent(6) = scale_weight_;
    if (b.want_base) {
      Eigen::Map<RowMajorX8d> J(jacobians[0], out_rows_, 8);
      const Matrix78d M = sim3_minus_jacobian(b.base);
      J.topRows(rows_).noalias() = (L() * err.J_i) * M;
      if (scale_row) J.row(rows_) = scale_tangent * M;
    }
    if (b.want_next) {
      Eigen::Map<RowMajorX8d> J(jacobians[1], out_rows_, 8);
      const Matrix78d M = sim3_minus_jacobian(b.next);
      J.topRows(rows_).noalias() = (L().middleCols<6>(3 * num_features_) * err.J_n_pose) * M;
      if (scale_row) J.row(rows_) = -scale_tangent * M;
    }
  }

  void velocity_jacobians(const Blocks& b, const Error& err, double** jacobians) const {
    Eigen::Index col = 3 * num_features_ + (with_next_ ? 6 : 0);
    if (end_link_) {
      if (b.want_end) {
        Eigen::Map<RowMajorX6d> J(jacobians[b.end_velocity], out_rows_, 6);
        J.setZero();
        J.topRows(rows_).noalias() = L().middleCols<6>(col) * err.J_u.topRows<6>();
      }
      col += 6;
    }
    if (b.want_start) {
      Eigen::Map<RowMajorX6d> J(jacobians[b.start_velocity], out_rows_, 6);
      J.setZero();
      J.topRows(rows_).noalias() = L().middleCols<6>(col) * err.J_u.bottomRows<6>();
    }
  }

  // ∂e_j/∂X_j = −s_i⁻¹·R_iᵀ, the linear part of T_i⁻¹; only feature j's columns of L see it.
  void landmark_jacobians(const Blocks& b, const Sim3& T_i_inv, double** jacobians) const {
    const Eigen::Matrix3d A = T_i_inv.scale() * T_i_inv.rotation().matrix();
    for (Eigen::Index j = 0; j < num_features_; ++j) {
      if (jacobians[b.first_landmark + j] == nullptr) continue;
      Eigen::Map<RowMajorX3d> J(jacobians[b.first_landmark + j], out_rows_, 3);
      J.setZero();
      J.topRows(rows_).noalias() = -L().middleCols<3>(3 * j) * A;
    }
  }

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

}  // namespace

ceres::CostFunction* make_submap_joining_cost(const Submap& submap, const Eigen::MatrixXd& sqrt_information,
                                              bool with_next, bool end_link, bool start_link,
                                              double handoff_log_scale_sigma, const Eigen::VectorXd& offset) {
  return new SubmapJoiningCost(submap, sqrt_information, offset, with_next, end_link, start_link,
                               handoff_log_scale_sigma);
}

}  // namespace srslam
