#include "local/models/motion_model.hpp"

#include "common/so3.hpp"
#include "local/models/filter_state.hpp"
#include "local/models/rotation_lanes.hpp"

namespace srslam {

Eigen::Matrix<double, 6, 6> process_noise_covariance(const MotionModelOptions& o, double dt) {
  Eigen::Matrix<double, 6, 6> Q = Eigen::Matrix<double, 6, 6>::Zero();
  Q.diagonal().head<3>().setConstant(o.sigma_acc_mps2 * o.sigma_acc_mps2 * dt * dt);
  Q.diagonal().tail<3>().setConstant(o.sigma_alpha_radps2 * o.sigma_alpha_radps2 * dt * dt);
  return Q;
}

Eigen::Matrix3d next_reference_rotation(const Eigen::Matrix3d& R_E, const Vector12d& cam, double dt) {
  return R_E * SO3::exp(cam.segment<3>(kCamRot)).matrix() * SO3::exp(cam.segment<3>(kCamAngVel) * dt).matrix();
}

MotionFrame motion_frame(const Eigen::Matrix3d& R_E, const Eigen::Matrix3d& R_E_next, double dt) {
  MotionFrame f;
  f.R_E = R_E;
  f.R_rel = R_E_next.transpose() * R_E;
  f.dt = dt;
  return f;
}

namespace {

using rotation_lanes::exp_lane;
using rotation_lanes::log_lane;
using rotation_lanes::multiply3;
constexpr int L = kCameraLanes;
static_assert(L == rotation_lanes::kLanes, "one batch is one set of rotation lanes");

// A 3×3 matrix per lane, entry-major (m[3r + c][lane]).
struct MatrixLanes {
  double m[9][L];
  void set(int l, const Eigen::Matrix3d& R) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) m[3 * r + c][l] = R(r, c);
  }
  Eigen::Matrix3d get(int l) const {
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = m[3 * r + c][l];
    return R;
  }
};

// Stage 1: Exp(δφ) and Exp(θ), θ = (ω + n_ω/2)δt. No branches, so the loop is vectorised;
// ok[l] is 0 where a series was out of range.
// The lane loops below are vectorised only if GCC need not check the buffers for overlap at
// run time (more than 10 checks and it gives up): hence __restrict on every one.
void exponentials(const CameraLanes& __restrict in, double dt, MatrixLanes& __restrict E_dphi,
                  MatrixLanes& __restrict E_theta, double (*__restrict ok)[L]) {
  for (int l = 0; l < L; ++l) {
    double E[9], T[9];
    const double t0 = (in.camera[kCamAngVel][l] + 0.5 * in.impulse[3][l]) * dt;
    const double t1 = (in.camera[kCamAngVel + 1][l] + 0.5 * in.impulse[4][l]) * dt;
    const double t2 = (in.camera[kCamAngVel + 2][l] + 0.5 * in.impulse[5][l]) * dt;
    ok[0][l] = exp_lane(in.camera[kCamRot][l], in.camera[kCamRot + 1][l], in.camera[kCamRot + 2][l], E) ? 1.0 : 0.0;
    ok[1][l] = exp_lane(t0, t1, t2, T) ? 1.0 : 0.0;
    for (int k = 0; k < 9; ++k) {
      E_dphi.m[k][l] = E[k];
      E_theta.m[k][l] = T[k];
    }
  }
}

// Stage 2: r' = r + R_E (Exp(δφ) u), u = (v + n_v/2)δt; δφ' = Log(R_rel Exp(δφ) Exp(θ));
// v' = v + n_v, ω' = ω + n_ω. ok[l] is 0 where the logarithm's series was out of range; the
// rotation it was applied to is left in `relative` for the fallback.
void motion(const MotionFrame& f, const CameraLanes& __restrict in, const MatrixLanes& __restrict E_dphi,
            const MatrixLanes& __restrict E_theta, double (*__restrict out)[L], MatrixLanes& __restrict relative,
            double* __restrict ok) {
  double RE[9], Rrel[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      RE[3 * r + c] = f.R_E(r, c);
      Rrel[3 * r + c] = f.R_rel(r, c);
    }
  for (int l = 0; l < L; ++l) {
    double E[9], T[9], ET[9], M[9], w[3], u[3], Eu[3];
    for (int k = 0; k < 9; ++k) {
      E[k] = E_dphi.m[k][l];
      T[k] = E_theta.m[k][l];
    }
    for (int k = 0; k < 3; ++k) u[k] = (in.camera[kCamVel + k][l] + 0.5 * in.impulse[k][l]) * f.dt;
    for (int r = 0; r < 3; ++r) Eu[r] = E[3 * r] * u[0] + E[3 * r + 1] * u[1] + E[3 * r + 2] * u[2];
    for (int r = 0; r < 3; ++r)
      out[kCamPos + r][l] = in.camera[kCamPos + r][l] + (RE[3 * r] * Eu[0] + RE[3 * r + 1] * Eu[1] + RE[3 * r + 2] * Eu[2]);
    multiply3(E, T, ET);
    multiply3(Rrel, ET, M);
    ok[l] = log_lane(M, w) ? 1.0 : 0.0;
    for (int k = 0; k < 3; ++k) {
      out[kCamRot + k][l] = w[k];
      out[kCamVel + k][l] = in.camera[kCamVel + k][l] + in.impulse[k][l];
      out[kCamAngVel + k][l] = in.camera[kCamAngVel + k][l] + in.impulse[3 + k][l];
    }
    for (int k = 0; k < 9; ++k) relative.m[k][l] = M[k];
  }
}

}  // namespace

// Not inlined: every caller (sigma points, the EKF, tests) must run this one compiled copy,
// or contractions into FMAs could differ between copies and break bit-identity.
[[gnu::noinline]] void propagate_camera_lanes(const MotionFrame& f, const CameraLanes& in, double out[12][L]) {
  MatrixLanes E_dphi, E_theta, relative;
  double exp_ok[2][L], log_ok[L];
  exponentials(in, f.dt, E_dphi, E_theta, exp_ok);
  // R_E_next is close to every sigma point's R', so the fallbacks are for the large spreads
  // (γ = √L schemes) only. Each one replaces just the rotation that was out of range, so the
  // other outputs of that lane are the same arithmetic as everywhere else.
  for (int l = 0; l < L; ++l) {
    if (exp_ok[0][l] == 0.0) {
      const Eigen::Vector3d dphi(in.camera[kCamRot][l], in.camera[kCamRot + 1][l], in.camera[kCamRot + 2][l]);
      E_dphi.set(l, SO3::exp(dphi).matrix());
    }
    if (exp_ok[1][l] == 0.0) {
      Eigen::Vector3d theta;
      for (int k = 0; k < 3; ++k) theta(k) = (in.camera[kCamAngVel + k][l] + 0.5 * in.impulse[3 + k][l]) * f.dt;
      E_theta.set(l, SO3::exp(theta).matrix());
    }
  }
  motion(f, in, E_dphi, E_theta, out, relative, log_ok);
  for (int l = 0; l < L; ++l) {
    if (log_ok[l] != 0.0) continue;
    const Eigen::Vector3d w = SO3(relative.get(l)).log();
    for (int k = 0; k < 3; ++k) out[kCamRot + k][l] = w(k);
  }
}

Vector12d propagate_camera(const Vector12d& cam, const Vector6d& n, const Eigen::Matrix3d& R_E,
                           const Eigen::Matrix3d& R_E_next, double dt, Matrix12d* J_cam, Matrix12x6d* J_n) {
  CameraLanes in{};
  for (int k = 0; k < 12; ++k) in.camera[k][0] = cam(k);
  for (int k = 0; k < 6; ++k) in.impulse[k][0] = n(k);
  double lanes[12][L];
  propagate_camera_lanes(motion_frame(R_E, R_E_next, dt), in, lanes);
  Vector12d out;
  for (int k = 0; k < 12; ++k) out(k) = lanes[k][0];
  if (!J_cam && !J_n) return out;

  // δφ' = Log(R_E'ᵀ R_E Exp(δφ) Exp(θ)): right perturbations pass through Exp(θ)ᵀ and the
  // inverse right Jacobian at δφ'.
  const Eigen::Vector3d dphi = cam.segment<3>(kCamRot);
  const Eigen::Vector3d theta = (cam.segment<3>(kCamAngVel) + 0.5 * n.tail<3>()) * dt;
  const Eigen::Vector3d u = (cam.segment<3>(kCamVel) + 0.5 * n.head<3>()) * dt;
  Eigen::Matrix3d Jr_dphi, Jr_theta;
  const Eigen::Matrix3d R = R_E * SO3::exp(dphi, J_cam ? &Jr_dphi : nullptr).matrix();
  const Eigen::Matrix3d E_theta = SO3::exp(theta, J_cam ? &Jr_theta : nullptr).matrix();
  const Eigen::Matrix3d Jr_inv_next = so3_right_jacobian_inverse(out.segment<3>(kCamRot));
  if (!J_cam) Jr_theta = so3_right_jacobian(theta);
  if (J_cam) {
    J_cam->setZero();
    J_cam->block<3, 3>(kCamPos, kCamPos).setIdentity();
    J_cam->block<3, 3>(kCamPos, kCamRot) = -R * SO3::hat(u) * Jr_dphi;
    J_cam->block<3, 3>(kCamPos, kCamVel) = R * dt;
    J_cam->block<3, 3>(kCamRot, kCamRot) = Jr_inv_next * E_theta.transpose() * Jr_dphi;
    J_cam->block<3, 3>(kCamRot, kCamAngVel) = Jr_inv_next * Jr_theta * dt;
    J_cam->block<3, 3>(kCamVel, kCamVel).setIdentity();
    J_cam->block<3, 3>(kCamAngVel, kCamAngVel).setIdentity();
  }
  if (J_n) {
    J_n->setZero();
    J_n->block<3, 3>(kCamPos, 0) = R * (0.5 * dt);
    J_n->block<3, 3>(kCamRot, 3) = Jr_inv_next * Jr_theta * (0.5 * dt);
    J_n->block<3, 3>(kCamVel, 0).setIdentity();
    J_n->block<3, 3>(kCamAngVel, 3).setIdentity();
  }
  return out;
}

}  // namespace srslam
