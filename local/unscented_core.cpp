#include "local/unscented_core.hpp"

#include "common/so3.hpp"
#include "local/measurement_model.hpp"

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
  PropagatedCameras out;
  out.plus.resize(La, 12);
  out.minus.resize(La, 12);
  out.center = propagate_camera(cam, Vector6d::Zero(), R_E, R_E_next, dt);
  // Each row is independent; the sums below run serially in row order, so the result does
  // not depend on the thread count.
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < La; ++i) {
    const Eigen::Matrix<double, 18, 1> d = w.gamma * C.row(i).transpose();
    if (d.isZero(0.0)) {
      out.plus.row(i) = out.center.transpose();
      out.minus.row(i) = out.center.transpose();
      continue;
    }
    out.plus.row(i) = propagate_camera(cam + d.head<12>(), d.tail<6>(), R_E, R_E_next, dt).transpose();
    out.minus.row(i) = propagate_camera(cam - d.head<12>(), -d.tail<6>(), R_E, R_E_next, dt).transpose();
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

SigmaProjections project_sigma_points(const PinholeRadTanCamera& camera, const FilterState& st,
                                      const Eigen::MatrixXd& S, double gamma,
                                      const std::vector<MeasurementTarget>& targets) {
  const Eigen::Index N = S.rows(), T = static_cast<Eigen::Index>(targets.size());
  const Eigen::Index c = st.layout.camera_offset();
  SigmaProjections p;
  p.center.setZero(2 * T);
  p.plus.setZero(N, 2 * T);
  p.minus.setZero(N, 2 * T);
  std::vector<char> bad(static_cast<size_t>(T) * static_cast<size_t>(N + 1), 0);

  // What every sigma point shares: each target's mean entry and, for inverse depth, its ray.
  // A row perturbs an entry only where the (upper) factor row reaches into it.
  struct TargetAtMean {
    MapEntryKind kind = MapEntryKind::xyz;
    Eigen::Index offset = -1, dim = 0;  // offset −1: a known point
    double entry[6] = {0, 0, 0, 0, 0, 0};
    Eigen::Vector3d ray = Eigen::Vector3d::Zero();
  };
  std::vector<TargetAtMean> at_mean(static_cast<size_t>(T));
  for (Eigen::Index t = 0; t < T; ++t) {
    const MeasurementTarget& tg = targets[static_cast<size_t>(t)];
    TargetAtMean& a = at_mean[static_cast<size_t>(t)];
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

  // One sigma point (row i, sign s; i = N is the centre) against every target.
  const auto project_row = [&](Eigen::Index i, double s, Eigen::Ref<Eigen::VectorXd> out) {
    const double g = i < N ? s * gamma : 0.0;
    Eigen::Vector3d r = st.x.segment<3>(c + kCamPos), dphi = st.x.segment<3>(c + kCamRot);
    if (i < N) {
      r += g * S.row(i).segment<3>(c + kCamPos).transpose();
      dphi += g * S.row(i).segment<3>(c + kCamRot).transpose();
    }
    const Eigen::Matrix3d R = st.R_E * SO3::exp(dphi).matrix();
    for (Eigen::Index t = 0; t < T; ++t) {
      const TargetAtMean& a = at_mean[static_cast<size_t>(t)];
      Eigen::Vector3d h;
      if (i < N && a.offset >= 0 && i < a.offset + a.dim) {
        double entry[6];
        for (Eigen::Index k = 0; k < a.dim; ++k) entry[k] = a.entry[k] + g * S(i, a.offset + k);
        const Eigen::Vector3d ray =
            a.kind == MapEntryKind::xyz ? Eigen::Vector3d::Zero() : inverse_depth_ray(entry[0], entry[1]);
        h = camera_frame_point(R, r, a.kind, entry, ray);
      } else {
        h = camera_frame_point(R, r, a.kind, a.entry, a.ray);
      }
      Eigen::Vector2d uv;
      if (!camera.project_fast(h, &uv)) {
        bad[static_cast<size_t>(t) * static_cast<size_t>(N + 1) + static_cast<size_t>(i)] = 1;
        uv.setZero();
      }
      out.segment<2>(2 * t) = uv;
    }
  };
  {
    Eigen::VectorXd row(2 * T);
    project_row(N, 0.0, row);
    p.center = row;
  }
#pragma omp parallel
  {
    Eigen::VectorXd row(2 * T);
#pragma omp for schedule(static)
    for (Eigen::Index i = 0; i < N; ++i) {
      project_row(i, +1.0, row);
      p.plus.row(i) = row.transpose();
      project_row(i, -1.0, row);
      p.minus.row(i) = row.transpose();
    }
  }
  p.predictable.assign(static_cast<size_t>(T), true);
  for (Eigen::Index t = 0; t < T; ++t)
    for (Eigen::Index i = 0; i <= N; ++i)
      if (bad[static_cast<size_t>(t) * static_cast<size_t>(N + 1) + static_cast<size_t>(i)]) p.predictable[static_cast<size_t>(t)] = false;
  return p;
}

MeasurementDeviations measurement_deviations(const SigmaProjections& p, const std::vector<Eigen::Index>& cols,
                                             const SigmaWeights& w) {
  const Eigen::Index N = p.plus.rows(), M = static_cast<Eigen::Index>(cols.size());
  MeasurementDeviations d;
  Eigen::MatrixXd plus(N, M), minus(N, M);
  Eigen::VectorXd center(M);
  for (Eigen::Index k = 0; k < M; ++k) {
    plus.col(k) = p.plus.col(cols[static_cast<size_t>(k)]);
    minus.col(k) = p.minus.col(cols[static_cast<size_t>(k)]);
    center(k) = p.center(cols[static_cast<size_t>(k)]);
  }
  d.mean = w.w_mean0 * center + w.w_i * (plus.colwise().sum() + minus.colwise().sum()).transpose();
  const Eigen::VectorXd& ref = w.about_central ? center : d.mean;
  d.dev_plus = plus.rowwise() - ref.transpose();
  d.dev_minus = minus.rowwise() - ref.transpose();
  d.dev_center = center - d.mean;
  d.difference = plus - minus;
  return d;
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
