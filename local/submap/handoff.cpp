#include "local/submap/handoff.hpp"

#include <cmath>
#include <set>

#include "common/so3.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/models/measurement_model.hpp"
#include "local/models/sigma_points.hpp"
#include "local/sqrt/symmetric_eigen.hpp"
#include "local/submap/state_blocks.hpp"

namespace srslam {

namespace {

// g maps [entries | r δφ v ω] to [entries in the camera frame | (r δφ) | v ω]: an XYZ point X
// becomes R_cᵀ(X − r); an inverse-depth point keeps ρ, its anchor moves like a point and its ray
// rotates, m' = R_cᵀ m.
Eigen::VectorXd to_camera_frame(const Eigen::VectorXd& x, const Eigen::Matrix3d& R_E, const std::vector<MapEntry>& kept,
                                Eigen::Index map_dim, bool keep_camera_pose) {
  const Eigen::Index new_map_dim = map_dim + (keep_camera_pose ? 6 : 0);
  Eigen::VectorXd y(new_map_dim + 6);
  const Eigen::Vector3d r = x.segment<3>(map_dim + kCamPos);
  const Eigen::Matrix3d Rt = (R_E * SO3::exp(x.segment<3>(map_dim + kCamRot)).matrix()).transpose();
  for (const MapEntry& e : kept) {
    const Eigen::Index o = e.offset;
    if (e.kind == MapEntryKind::xyz) {
      y.segment<3>(o) = Rt * (x.segment<3>(o) - r);
    } else {
      y.segment<2>(o) = ray_azimuth_elevation(Rt * inverse_depth_ray(x(o), x(o + 1)));
      y(o + 2) = x(o + 2);
      y.segment<3>(o + 3) = Rt * (x.segment<3>(o + 3) - r);
    }
  }
  if (keep_camera_pose) y.segment<6>(map_dim) = x.segment<6>(map_dim + kCamPos);  // [r δφ]
  y.segment<3>(new_map_dim) = x.segment<3>(map_dim + kCamVel);
  y.segment<3>(new_map_dim + 3) = x.segment<3>(map_dim + kCamAngVel);
  return y;
}

// The unscented transform of N(xj, Pj) through to_camera_frame in the central form, positive
// semidefinite by construction; the square root comes from the eigen-decomposition, which
// tolerates the block's zero directions (an anchor that still equals the camera position).
void unscented_change_of_frame(const Eigen::VectorXd& xj, const Eigen::MatrixXd& Pj, const Eigen::Matrix3d& R_E,
                               const std::vector<MapEntry>& kept, Eigen::Index map_dim, bool keep_camera_pose,
                               Eigen::VectorXd* ymean, Eigen::MatrixXd* Py) {
  const Eigen::Index L = xj.size();
  const auto g = [&](const Eigen::VectorXd& x) { return to_camera_frame(x, R_E, kept, map_dim, keep_camera_pose); };
  const Eigen::MatrixXd Sj = semidefinite_square_root(Pj);
  SigmaScheme central;
  central.kind = SigmaSchemeKind::central;
  const SigmaWeights w = sigma_weights(central, static_cast<long>(L));
  const Eigen::VectorXd y0 = g(xj);
  // One pass: each sigma point's deviation from the central point feeds both the covariance
  // and the mean (taken about y0, so azimuths that wrap at ±π stay put).
  Eigen::VectorXd dsum = Eigen::VectorXd::Zero(y0.size());
  *Py = Eigen::MatrixXd::Zero(y0.size(), y0.size());
  for (Eigen::Index i = 0; i < L; ++i)
    for (int sgn = -1; sgn <= 1; sgn += 2) {
      Eigen::VectorXd d = g(xj + sgn * w.gamma * Sj.col(i)) - y0;
      for (const MapEntry& e : kept)
        if (e.kind == MapEntryKind::inverse_depth) d(e.offset) = std::remainder(d(e.offset), 2 * M_PI);
      dsum += d;
      *Py += w.w_i * d * d.transpose();
    }
  *ymean = y0 + w.w_i * dsum;
}

}  // namespace

void change_of_frame(const Filter& filter, const std::vector<long>& visible, bool keep_camera_pose, FilterState* x0,
                     Eigen::MatrixXd* P0) {
  const FilterState& st = filter.state();
  const std::map<long, size_t> index = entry_index(st.layout);
  std::vector<Eigen::Index> cols;
  std::vector<MapEntry> kept;  // with offsets into the joint vector
  for (long id : visible) {
    const auto it = index.find(id);
    if (it == index.end()) continue;
    MapEntry e = st.layout.entries[it->second];
    for (Eigen::Index c : columns_of(e)) cols.push_back(c);
    e.offset = static_cast<Eigen::Index>(cols.size()) - entry_dim(e.kind);
    kept.push_back(e);
  }
  const Eigen::Index cam = st.layout.camera_offset();
  const Eigen::Index map_dim = static_cast<Eigen::Index>(cols.size());
  for (Eigen::Index i = 0; i < kCameraDim; ++i) cols.push_back(cam + i);
  const Eigen::Index new_map_dim = map_dim + (keep_camera_pose ? 6 : 0);
  const Eigen::Index L = map_dim + kCameraDim;
  const Eigen::MatrixXd Pj = select_block(filter.covariance(), cols);
  Eigen::VectorXd xj(L);
  for (Eigen::Index i = 0; i < L; ++i) xj(i) = st.x(cols[static_cast<size_t>(i)]);
  Eigen::VectorXd ymean;
  Eigen::MatrixXd Py;
  unscented_change_of_frame(xj, Pj, st.R_E, kept, map_dim, keep_camera_pose, &ymean, &Py);

  x0->layout = MapLayout();
  for (const MapEntry& e : kept) x0->layout.entries.push_back(e);  // offsets match the joint order
  if (keep_camera_pose)
    for (const long id : {kOldCameraPositionId, kOldCameraRotationId}) append_static_entry(&x0->layout, id);
  x0->R_E = Eigen::Matrix3d::Identity();
  x0->x.setZero(new_map_dim + kCameraDim);
  x0->x.head(new_map_dim) = ymean.head(new_map_dim);
  x0->x.segment<6>(new_map_dim + kCamVel) = ymean.segment<6>(new_map_dim);
  P0->setZero(new_map_dim + kCameraDim, new_map_dim + kCameraDim);
  // The camera pose rows stay exactly zero: the base is the camera.
  P0->topLeftCorner(new_map_dim, new_map_dim) = Py.topLeftCorner(new_map_dim, new_map_dim);
  P0->block(0, new_map_dim + kCamVel, new_map_dim, 6) = Py.topRightCorner(new_map_dim, 6);
  P0->block(new_map_dim + kCamVel, 0, 6, new_map_dim) = Py.bottomLeftCorner(6, new_map_dim);
  P0->block<6, 6>(new_map_dim + kCamVel, new_map_dim + kCamVel) = Py.bottomRightCorner(6, 6);
}

bool start_from_handoff(const SubmapHandoff& h, const std::vector<long>& previous_export_ids,
                        const HandoffStartOptions& options, SubmapStart* start) {
  const Eigen::Index n = h.mean.size();
  if (h.entry_ids.size() != h.entry_kinds.size() || h.sqrt_covariance.rows() != n || h.sqrt_covariance.cols() != n)
    return false;
  FilterState& x0 = start->state;
  x0 = FilterState();
  x0.x = h.mean;
  x0.R_E = h.rotation_reference;
  const std::set<long> exported(previous_export_ids.begin(), previous_export_ids.end());
  start->inherited_ids.clear();
  InheritedPrior& prior = start->prior;
  prior = InheritedPrior();
  std::vector<Eigen::Index> prior_rows;  // state rows of the prior, in its order
  for (size_t k = 0; k < h.entry_ids.size(); ++k) {
    MapEntry e;
    e.id = h.entry_ids[k];
    e.kind = h.entry_kinds[k] == 0 ? MapEntryKind::xyz : MapEntryKind::inverse_depth;
    e.offset = x0.layout.map_dim();
    x0.layout.entries.push_back(e);
    start->inherited_ids.push_back(e.id);
    const bool inverse_depth = e.kind == MapEntryKind::inverse_depth;
    if (!exported.count(e.id) || (inverse_depth && !options.subtract_inverse_depth_prior)) continue;
    prior.features.push_back({e.id, inverse_depth, static_cast<Eigen::Index>(prior_rows.size())});
    for (Eigen::Index a = 0; a < (inverse_depth ? 6 : 3); ++a) prior_rows.push_back(e.offset + a);
  }
  if (x0.layout.state_dim() != n) return false;
  const Eigen::MatrixXd P = h.sqrt_covariance.transpose() * h.sqrt_covariance;
  const auto finish_prior = [&](const Eigen::VectorXd& x, const Eigen::MatrixXd& cov) {
    prior.covariance = select_block(cov, prior_rows);
    prior.mean.resize(static_cast<Eigen::Index>(prior_rows.size()));
    for (size_t a = 0; a < prior_rows.size(); ++a) prior.mean(static_cast<Eigen::Index>(a)) = x(prior_rows[a]);
  };
  if (!options.keep_start_velocity) {
    finish_prior(x0.x, P);
    start->covariance = P;
    return true;
  }
  // The start velocity's copy goes in after the inherited features: x' = A·x, P' = A·P·Aᵀ, its
  // two entries exact copies of the camera's v and ω (so P' is semidefinite, like the pose
  // rows that are exactly zero).
  const Eigen::Index m = n - kCameraDim;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n + 6, n);
  A.topLeftCorner(m, m).setIdentity();
  A.block(m, m + kCamVel, 6, 6).setIdentity();
  A.bottomRightCorner(kCameraDim, kCameraDim).setIdentity();
  for (const long id : {kStartVelocityId, kStartAngularVelocityId}) append_static_entry(&x0.layout, id);
  x0.x = A * h.mean;
  start->covariance = A * P * A.transpose();
  // The feature rows are below m, so A leaves them where they were.
  prior.start_velocity_row = static_cast<Eigen::Index>(prior_rows.size());
  for (Eigen::Index a = 0; a < 6; ++a) prior_rows.push_back(m + a);
  finish_prior(x0.x, start->covariance);
  return true;
}

}  // namespace srslam
