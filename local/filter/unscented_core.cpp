#include "local/filter/unscented_core.hpp"

#include <algorithm>

#include "common/so3.hpp"
#include "local/models/measurement_model.hpp"
#include "local/models/motion_model.hpp"
#include "local/models/rotation_lanes.hpp"

namespace srslam {

Eigen::MatrixXd augmented_camera_rows(const Eigen::MatrixXd& S, Eigen::Index c, const Eigen::Matrix<double, 6, 6>& SQ) {
  const Eigen::Index N = S.rows();
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(N + kProcessNoiseDim, kCameraDim + kProcessNoiseDim);
  C.topLeftCorner(N, kCameraDim) = S.middleCols(c, kCameraDim);
  C.bottomRightCorner(kProcessNoiseDim, kProcessNoiseDim) = SQ;
  return C;
}

PropagatedCameras propagate_sigma_cameras(const Vector12d& cam, const Eigen::MatrixXd& C, const SigmaWeights& w,
                                          const Eigen::Matrix3d& R_E, const Eigen::Matrix3d& R_E_next, double dt) {
  const Eigen::Index La = C.rows();
  constexpr int L = kCameraLanes;
  PropagatedCameras out;
  out.plus.resize(La, 12);
  out.minus.resize(La, 12);
  const MotionFrame frame = motion_frame(R_E, R_E_next, dt);
  {
    CameraLanes in{};
    for (int k = 0; k < 12; ++k) in.camera[k][0] = cam(k);
    double lanes[12][L];
    propagate_camera_lanes(frame, in, lanes);
    for (int k = 0; k < 12; ++k) out.center(k) = lanes[k][0];
  }
  // A batch holds the + and − points of L/2 rows. Each lane's result depends on its own
  // inputs only (motion_model.hpp), so neither the batching nor the thread count changes a bit.
  constexpr Eigen::Index kRowsPerBatch = L / 2;
  const Eigen::Index batches = (La + kRowsPerBatch - 1) / kRowsPerBatch;
#pragma omp parallel for schedule(static)
  for (Eigen::Index b = 0; b < batches; ++b) {
    const Eigen::Index i0 = b * kRowsPerBatch, rows = std::min(kRowsPerBatch, La - i0);
    CameraLanes in{};
    bool moved[kRowsPerBatch] = {};
    for (Eigen::Index r = 0; r < rows; ++r) {
      const Eigen::Matrix<double, 18, 1> d = w.gamma * C.row(i0 + r).transpose();
      moved[r] = !d.isZero(0.0);
      const Vector12d x_plus = cam + d.head<12>(), x_minus = cam - d.head<12>();
      for (int k = 0; k < 12; ++k) {
        in.camera[k][2 * r] = x_plus(k);
        in.camera[k][2 * r + 1] = x_minus(k);
      }
      for (int k = 0; k < 6; ++k) {
        in.impulse[k][2 * r] = d(12 + k);
        in.impulse[k][2 * r + 1] = -d(12 + k);
      }
    }
    double lanes[12][L];
    propagate_camera_lanes(frame, in, lanes);
    for (Eigen::Index r = 0; r < rows; ++r)
      for (int k = 0; k < 12; ++k) {
        // A row that moves nothing gives the centre itself, exactly.
        out.plus(i0 + r, k) = moved[r] ? lanes[k][2 * r] : out.center(k);
        out.minus(i0 + r, k) = moved[r] ? lanes[k][2 * r + 1] : out.center(k);
      }
  }
  // Σ W χ' written about the centre (W0 + 2·La·Wi = 1 in every scheme): a component that no
  // sigma point moves then has a mean, and an e0 = χ'0 − mean, of exactly zero. The plain sum
  // W0·χ'0 + Wi·Σχ' leaves |W0|·ε rounding there (1e-31 to 1e-14 measured), which the W0
  // downdate of the square-root filters meets at an exactly zero pivot and fails on, while
  // the UKF's semidefinite Cholesky absorbs it: a spurious recovery, SRUKF only.
  Vector12d sum = Vector12d::Zero();
  for (Eigen::Index i = 0; i < La; ++i)
    sum += (out.plus.row(i).transpose() - out.center) + (out.minus.row(i).transpose() - out.center);
  out.mean = out.center + w.w_i * sum;
  return out;
}

namespace {

constexpr int kLanes = rotation_lanes::kLanes;

// Sigma points of one sign (+, − or the centre) in batches of kLanes rows: rows [0, rows) are
// real, the rest of the last batch is padding that is computed and never stored.
struct SigmaSet {
  double gamma;       // +γ, −γ, or 0 for the centre
  Eigen::Index rows;  // N, N or 1
};

// The pose of every sigma point of a set: r and R = R_E Exp(δφ) (row-major), one row each.
using PoseRows = Eigen::Matrix<double, Eigen::Dynamic, 12>;
constexpr int kPosePos = 0, kPoseRot = 3;

// kLanes entries of column `col` of S from row i0, zero past the last row.
void load_column(const Eigen::MatrixXd& S, Eigen::Index col, Eigen::Index i0, double out[kLanes]) {
  const double* c = S.col(col).data();
  if (i0 + kLanes <= S.rows()) {
    for (int l = 0; l < kLanes; ++l) out[l] = c[i0 + l];
  } else {
    for (int l = 0; l < kLanes; ++l) out[l] = i0 + l < S.rows() ? c[i0 + l] : 0.0;
  }
}

// Out of line: the compiler fuses a multiply and an add where its vectoriser finds the pair, so
// inlined, this would round as the caller's shape decides, and an edit of the caller could change
// a bit of the results.
__attribute__((noinline)) void sigma_poses(const FilterState& st, const Eigen::MatrixXd& S, const SigmaSet& set,
                                           PoseRows* poses) {
  const Eigen::Index c = st.layout.camera_offset();
  const Eigen::Index batches = (set.rows + kLanes - 1) / kLanes;
  poses->resize(batches * kLanes, 12);
  double RE[9];
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) RE[3 * r + k] = st.R_E(r, k);
  for (Eigen::Index b = 0; b < batches; ++b) {
    const Eigen::Index i0 = b * kLanes;
    double pos[3][kLanes], rot[3][kLanes], R[9][kLanes], ok[kLanes];
    for (int k = 0; k < 3; ++k) {
      double s_pos[kLanes], s_rot[kLanes];
      load_column(S, c + kCamPos + k, i0, s_pos);
      load_column(S, c + kCamRot + k, i0, s_rot);
      for (int l = 0; l < kLanes; ++l) {
        pos[k][l] = st.x(c + kCamPos + k) + set.gamma * s_pos[l];
        rot[k][l] = st.x(c + kCamRot + k) + set.gamma * s_rot[l];
      }
    }
    for (int l = 0; l < kLanes; ++l) {
      double E[9], RL[9];
      ok[l] = rotation_lanes::exp_lane(rot[0][l], rot[1][l], rot[2][l], E) ? 1.0 : 0.0;
      rotation_lanes::multiply3(RE, E, RL);
      for (int k = 0; k < 9; ++k) R[k][l] = RL[k];
    }
    for (int l = 0; l < kLanes; ++l) {
      if (ok[l] == 0.0) {  // beyond the series' range: the plain exponential
        const Eigen::Matrix3d Rl = st.R_E * SO3::exp(Eigen::Vector3d(rot[0][l], rot[1][l], rot[2][l])).matrix();
        for (int r = 0; r < 3; ++r)
          for (int k = 0; k < 3; ++k) R[3 * r + k][l] = Rl(r, k);
      }
      for (int k = 0; k < 3; ++k) (*poses)(i0 + l, kPosePos + k) = pos[k][l];
      for (int k = 0; k < 9; ++k) (*poses)(i0 + l, kPoseRot + k) = R[k][l];
    }
  }
}

// What a target contributes to the point in the camera frame, per lane: h = Rᵀ(s·(P − r) + m),
// camera_frame_point in lane form (XYZ: P = X, s = 1, m = 0; inverse depth: P = T_FO, s = ρ,
// m = m(θ, φ); a known point: P = X).
struct TargetLanes {
  double P[3][kLanes], scale[kLanes], ray[3][kLanes];
};

// Pixels of one batch (SIMD across lanes); valid[l] is 0 where the camera cannot project.
void project_lanes(const PinholeRadTanCamera& camera, const PoseRows& poses, Eigen::Index i0,
                   const TargetLanes& __restrict tg, double* __restrict u, double* __restrict v,
                   double* __restrict valid) {
  const double* pose[12];
  for (int k = 0; k < 12; ++k) pose[k] = poses.col(k).data() + i0;
  const double min_depth = PinholeRadTanCamera::kMinDepth, max_r2 = camera.max_valid_radius2();
  const double* pinhole = camera.pinhole4();
  const double* dist = camera.dist5();
  for (int l = 0; l < kLanes; ++l) {
    double d[3], h[3], uv[2];
    for (int k = 0; k < 3; ++k) d[k] = tg.scale[l] * (tg.P[k][l] - pose[kPosePos + k][l]) + tg.ray[k][l];
    for (int k = 0; k < 3; ++k)  // (Rᵀd)_k: column k of R
      h[k] = pose[kPoseRot + k][l] * d[0] + pose[kPoseRot + 3 + k][l] * d[1] + pose[kPoseRot + 6 + k][l] * d[2];
    // One division per lane (the vector divider is the slowest unit here): the camera model
    // gets the point already on the z = 1 plane.
    const double inv_z = 1.0 / h[2];
    const double xy1[3] = {h[0] * inv_z, h[1] * inv_z, 1.0};
    // PinholeRadTanCamera::project_fast's tests, with & so that the loop has no branch.
    const bool ok = (h[2] > min_depth) & (xy1[0] * xy1[0] + xy1[1] * xy1[1] <= max_r2);
    project_pinhole_radtan(pinhole, dist, xy1, uv);
    u[l] = ok ? uv[0] : 0.0;
    v[l] = ok ? uv[1] : 0.0;
    valid[l] = ok ? 1.0 : 0.0;
  }
}

// What every sigma point shares: a target's mean entry and, for inverse depth, its ray.
// A row perturbs an entry only where the (upper) factor row reaches into it.
struct TargetAtMean {
  MapEntryKind kind = MapEntryKind::xyz;
  Eigen::Index offset = -1, dim = 0;  // offset −1: a known point
  double entry[6] = {0, 0, 0, 0, 0, 0};
  Eigen::Vector3d ray = Eigen::Vector3d::Zero();
};

std::vector<TargetAtMean> targets_at_mean(const FilterState& st, const std::vector<MeasurementTarget>& targets) {
  std::vector<TargetAtMean> at_mean(targets.size());
  for (size_t t = 0; t < targets.size(); ++t) {
    const MeasurementTarget& tg = targets[t];
    TargetAtMean& a = at_mean[t];
    if (tg.kind == MeasurementTarget::Kind::known_point) {
      for (int k = 0; k < 3; ++k) a.entry[k] = tg.known_point(k);
    } else {
      const MapEntry& e = st.layout.entries[tg.entry];
      a.kind = e.kind;
      a.offset = e.offset;
      a.dim = entry_dim(e.kind);
      for (Eigen::Index k = 0; k < a.dim; ++k) a.entry[k] = st.x(e.offset + k);
      if (a.kind == MapEntryKind::inverse_depth) a.ray = inverse_depth_ray(a.entry[0], a.entry[1]);
    }
  }
  return at_mean;
}

// A target is predictable when no batch of any of its sigma points failed to project.
std::vector<bool> predictable_targets(const std::vector<char>& bad, Eigen::Index T, Eigen::Index per_target) {
  std::vector<bool> predictable(static_cast<size_t>(T), true);
  for (Eigen::Index t = 0; t < T; ++t)
    for (Eigen::Index b = 0; b < per_target; ++b)
      if (bad[static_cast<size_t>(t * per_target + b)]) predictable[static_cast<size_t>(t)] = false;
  return predictable;
}

}  // namespace

SigmaProjections project_sigma_points(const PinholeRadTanCamera& camera, const FilterState& st,
                                      const Eigen::MatrixXd& S, double gamma,
                                      const std::vector<MeasurementTarget>& targets) {
  const Eigen::Index N = S.rows(), T = static_cast<Eigen::Index>(targets.size());
  SigmaProjections p;
  p.center.resize(2 * T);
  p.plus.resize(N, 2 * T);
  p.minus.resize(N, 2 * T);
  const std::vector<TargetAtMean> at_mean = targets_at_mean(st, targets);

  // The rotation of a sigma point is shared by all targets: one exponential per sigma point,
  // then one batch of pixels per (target, set, batch of rows).
  const SigmaSet sets[3] = {{gamma, N}, {-gamma, N}, {0.0, 1}};
  PoseRows poses[3];
  for (int s = 0; s < 3; ++s) sigma_poses(st, S, sets[s], &poses[s]);
  const Eigen::Index batches[3] = {poses[0].rows() / kLanes, poses[1].rows() / kLanes, 1};
  const Eigen::Index per_target = batches[0] + batches[1] + batches[2];
  std::vector<char> bad(static_cast<size_t>(T * per_target), 0);

#pragma omp parallel for schedule(static)
  for (Eigen::Index job = 0; job < T * per_target; ++job) {
    const Eigen::Index t = job / per_target;
    Eigen::Index b = job % per_target;
    int s = 0;
    while (b >= batches[s]) b -= batches[s++];
    const SigmaSet& set = sets[s];
    const TargetAtMean& a = at_mean[static_cast<size_t>(t)];
    const Eigen::Index i0 = b * kLanes;
    const bool centre = set.gamma == 0.0;

    // The target's entry at each sigma point of the batch: the mean plus ±γ times the rows'
    // entries in its columns (zero past the entry's last row, S being upper). Written here, not
    // in a helper: as one, inlined it rounds differently (see sigma_poses), out of line it is slower.
    const bool moves = a.offset >= 0 && !centre;
    const auto entry_lanes = [&](Eigen::Index k, double out[kLanes]) {
      if (!moves) {
        for (int l = 0; l < kLanes; ++l) out[l] = a.entry[k];
        return;
      }
      double s_col[kLanes];
      load_column(S, a.offset + k, i0, s_col);
      for (int l = 0; l < kLanes; ++l) out[l] = a.entry[k] + set.gamma * s_col[l];
    };
    TargetLanes tl;
    if (a.kind == MapEntryKind::xyz) {  // also a known point
      for (int k = 0; k < 3; ++k) {
        entry_lanes(k, tl.P[k]);
        for (int l = 0; l < kLanes; ++l) tl.ray[k][l] = 0.0;
      }
      for (int l = 0; l < kLanes; ++l) tl.scale[l] = 1.0;
    } else {
      double azimuth[kLanes], elevation[kLanes];
      entry_lanes(0, azimuth);
      entry_lanes(1, elevation);
      entry_lanes(2, tl.scale);
      for (int k = 0; k < 3; ++k) entry_lanes(3 + k, tl.P[k]);
      // Only rows that reach into θ, φ (i ≤ offset + 1) move the ray off the mean's.
      const bool ray_moves = moves && i0 <= a.offset + 1;
      for (int l = 0; l < kLanes; ++l) {
        const Eigen::Vector3d m = ray_moves ? inverse_depth_ray(azimuth[l], elevation[l]) : a.ray;
        for (int k = 0; k < 3; ++k) tl.ray[k][l] = m(k);
      }
    }
    double u[kLanes], v[kLanes], valid[kLanes];
    project_lanes(camera, poses[s], i0, tl, u, v, valid);

    const Eigen::Index real = std::min<Eigen::Index>(kLanes, set.rows - i0);
    double* u_out = s == 0 ? &p.plus(i0, 2 * t) : s == 1 ? &p.minus(i0, 2 * t) : &p.center(2 * t);
    double* v_out = s == 0 ? &p.plus(i0, 2 * t + 1) : s == 1 ? &p.minus(i0, 2 * t + 1) : &p.center(2 * t + 1);
    for (Eigen::Index l = 0; l < real; ++l) {
      u_out[l] = u[l];
      v_out[l] = v[l];
      if (valid[l] == 0.0) bad[static_cast<size_t>(job)] = 1;
    }
  }
  p.predictable = predictable_targets(bad, T, per_target);
  return p;
}

namespace {

// ȳ of one measurement column: W0·ζ0 + Wi·Σ(ζ+i + ζ−i).
double column_mean(const SigmaProjections& p, Eigen::Index col, const SigmaWeights& w) {
  return w.w_mean0 * p.center(col) + w.w_i * (p.plus.col(col).sum() + p.minus.col(col).sum());
}

}  // namespace

MeasurementDeviations measurement_deviations(const SigmaProjections& p, const std::vector<Eigen::Index>& cols,
                                             const SigmaWeights& w) {
  const Eigen::Index N = p.plus.rows(), M = static_cast<Eigen::Index>(cols.size());
  MeasurementDeviations d;
  d.mean.resize(M);
  d.dev_center.resize(M);
  d.dev_plus.resize(N, M);
  d.dev_minus.resize(N, M);
  d.difference.resize(N, M);
  // Column by column straight from the projections: no gathered copies of them.
  for (Eigen::Index k = 0; k < M; ++k) {
    const Eigen::Index col = cols[static_cast<size_t>(k)];
    const double center = p.center(col);
    d.mean(k) = column_mean(p, col, w);
    const double ref = w.about_central ? center : d.mean(k);
    d.dev_plus.col(k) = p.plus.col(col).array() - ref;
    d.dev_minus.col(k) = p.minus.col(col).array() - ref;
    d.difference.col(k) = p.plus.col(col) - p.minus.col(col);
    d.dev_center(k) = center - d.mean(k);
  }
  return d;
}

Eigen::Matrix2d target_deviation_covariance(const SigmaProjections& p, size_t target, const SigmaWeights& w,
                                            Eigen::Vector2d* mean) {
  const Eigen::Index cu = 2 * static_cast<Eigen::Index>(target), cv = cu + 1;
  const Eigen::Vector2d y(column_mean(p, cu, w), column_mean(p, cv, w));
  const Eigen::Vector2d center(p.center(cu), p.center(cv));
  const Eigen::Vector2d ref = w.about_central ? center : y;
  // Σ over the ± points of the deviations' outer products, in one pass and no temporaries.
  double uu = 0, uv = 0, vv = 0;
  const double *pu = p.plus.col(cu).data(), *pv = p.plus.col(cv).data();
  const double *mu = p.minus.col(cu).data(), *mv = p.minus.col(cv).data();
  for (Eigen::Index i = 0; i < p.plus.rows(); ++i) {
    const double a = pu[i] - ref(0), b = pv[i] - ref(1), c = mu[i] - ref(0), e = mv[i] - ref(1);
    uu += a * a + c * c;
    uv += a * b + c * e;
    vv += b * b + e * e;
  }
  const Eigen::Vector2d e0 = center - y;
  Eigen::Matrix2d P;
  P << uu, uv, uv, vv;
  *mean = y;
  return w.w_i * P + w.w_cov0 * e0 * e0.transpose();
}

std::vector<Eigen::Index> measurement_columns(const std::vector<size_t>& targets) {
  std::vector<Eigen::Index> cols;
  for (size_t t : targets) {
    cols.push_back(static_cast<Eigen::Index>(2 * t));
    cols.push_back(static_cast<Eigen::Index>(2 * t + 1));
  }
  return cols;
}

SigmaWeights step_weights(const SigmaScheme& configured, long dimension, bool central) {
  SigmaWeights w = sigma_weights(configured, dimension);
  if (central) {
    // Julier's modified form with the configured spread: deviations about χ0, no W0 term.
    w.about_central = true;
    w.w_cov0 = 0.0;
  }
  return w;
}

}  // namespace srslam
