#include "local/submap/information_export.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>

#include "local/filter/feature_conversion.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/sqrt/symmetric_eigen.hpp"
#include "local/submap/state_blocks.hpp"

namespace srslam {

namespace {

// Where the export's quantities sit: the filter's columns (a feature's 3, or 6 for an inherited
// inverse-depth feature kept for the subtraction; the camera's; the start velocity's) and,
// beside them, where each feature starts among those columns.
struct ExportColumns {
  std::vector<Eigen::Index> cols, first_col;
  Eigen::Index feature_cols = 0;
};

ExportColumns export_columns(const FilterState& st, const std::vector<long>& ids, bool start_velocity_in_state,
                             bool handoff_velocity) {
  const std::map<long, size_t> index = entry_index(st.layout);
  ExportColumns c;
  for (long id : ids) {
    c.first_col.push_back(static_cast<Eigen::Index>(c.cols.size()));
    for (Eigen::Index k : columns_of(st.layout.entries[index.at(id)])) c.cols.push_back(k);
  }
  c.feature_cols = static_cast<Eigen::Index>(c.cols.size());
  const Eigen::Index cam = st.layout.camera_offset();
  const Eigen::Index camera_columns = handoff_velocity ? kCameraDim : 6;
  for (Eigen::Index i = 0; i < camera_columns; ++i) c.cols.push_back(cam + i);  // r, δφ (v, ω) at the close
  if (start_velocity_in_state)
    for (const long id : {kStartVelocityId, kStartAngularVelocityId})
      for (Eigen::Index k : columns_of(st.layout.entries[index.at(id)])) c.cols.push_back(k);
  return c;
}

// The hand-off prior mapped into the filter's columns by a sparse A (prior rows → filter
// columns), with μ_prior − μ_post beside each filter column it reaches.
struct PriorMap {
  std::vector<Eigen::Index> filter_pos, prior_pos;  // A's rows (filter columns) and columns (prior rows)
  std::vector<double> prior_minus_post;             // per filter_pos, μ_prior − μ_post in the filter's columns
  std::vector<std::array<Eigen::Index, 2>> a_at;    // A's non-zeros: (row among filter_pos, column among prior_pos)
  std::vector<double> a_value;

  void add_identity(Eigen::Index filter_col, Eigen::Index prior_row, double prior_minus) {
    a_at.push_back({static_cast<Eigen::Index>(filter_pos.size()), static_cast<Eigen::Index>(prior_pos.size())});
    a_value.push_back(1.0);
    filter_pos.push_back(filter_col);
    prior_pos.push_back(prior_row);
    prior_minus_post.push_back(prior_minus);
  }

  // A feature handed off in inverse depth and converted during the submap: A is the Jacobian of
  // X = T_FO + m(θ, φ)/ρ at the posterior point (θ, φ, ρ from the posterior X and the prior's
  // anchor), the only place the prior itself is linearised.
  void add_converted(Eigen::Index f0, Eigen::Index prior_row, const Vector6d& prior_entry, const Eigen::Vector3d& X) {
    const Eigen::Vector3d ray = X - prior_entry.tail<3>();
    if (!(ray.norm() > 1e-9)) return;  // the point on its anchor: no inverse-depth form of it
    Vector6d at;
    at.head<2>() = ray_azimuth_elevation(ray.normalized());
    at(2) = 1.0 / ray.norm();
    at.tail<3>() = prior_entry.tail<3>();
    Eigen::Matrix<double, 3, 6> J;
    inverse_depth_to_xyz(at, &J);
    Vector6d diff = prior_entry - at;
    diff(0) = std::remainder(diff(0), 2 * M_PI);
    const Eigen::Vector3d dX = J * diff;
    const Eigen::Index row0 = static_cast<Eigen::Index>(filter_pos.size()), col0 = static_cast<Eigen::Index>(prior_pos.size());
    for (Eigen::Index a = 0; a < 3; ++a) {
      filter_pos.push_back(f0 + a);
      prior_minus_post.push_back(dX(a));
    }
    for (Eigen::Index b = 0; b < 6; ++b) prior_pos.push_back(prior_row + b);
    for (Eigen::Index a = 0; a < 3; ++a)
      for (Eigen::Index b = 0; b < 6; ++b) {
        a_at.push_back({row0 + a, col0 + b});
        a_value.push_back(J(a, b));
      }
  }
};

// A maps the prior to the filter's columns: the identity on an XYZ point, an inverse-depth
// feature still in its six coordinates and the start velocity; add_converted for a feature
// handed off in inverse depth and converted since.
PriorMap map_prior(const FilterState& st, const std::vector<long>& ids, const ExportColumns& c,
                   const InheritedPrior& pr, bool start_velocity_in_state) {
  const std::map<long, size_t> index = entry_index(st.layout);
  const Eigen::Index nf = static_cast<Eigen::Index>(c.cols.size());
  PriorMap map;
  for (const InheritedPrior::Entry& p : pr.features) {
    const auto it = std::find(ids.begin(), ids.end(), p.id);
    if (it == ids.end()) continue;  // deleted in this submap: its prior marginalises with it
    const size_t k = static_cast<size_t>(it - ids.begin());
    const Eigen::Index f0 = c.first_col[k];
    const Eigen::Index x0 = c.cols[static_cast<size_t>(f0)];
    const bool still_inverse_depth = st.layout.entries[index.at(p.id)].kind == MapEntryKind::inverse_depth;
    if (!p.inverse_depth || still_inverse_depth) {
      for (Eigen::Index a = 0; a < (p.inverse_depth ? 6 : 3); ++a) {
        double d = pr.mean(p.row + a) - st.x(x0 + a);
        if (p.inverse_depth && a == 0) d = std::remainder(d, 2 * M_PI);  // azimuth
        map.add_identity(f0 + a, p.row + a, d);
      }
      continue;
    }
    map.add_converted(f0, p.row, pr.mean.segment<6>(p.row), st.x.segment<3>(x0));
  }
  if (start_velocity_in_state && pr.start_velocity_row >= 0)
    for (Eigen::Index a = 0; a < 6; ++a)
      map.add_identity(nf - 6 + a, pr.start_velocity_row + a,
                       pr.mean(pr.start_velocity_row + a) - st.x(c.cols[static_cast<size_t>(nf - 6 + a)]));
  return map;
}

// Λ ← Λ − Aᵀ-mapped prior information; returns g = Λ_prior·(μ_prior − μ_post) in the filter's
// columns. The likelihood's mean is not the posterior's: Λ_lik·μ_lik = Λ_post·μ_post −
// Λ_prior·μ_prior, so in the export's error coordinates (about μ_post) μ_lik − μ_post = −Λ_lik⁺·g.
// Left out, the joined problem pulls the shared block back towards the prior's mean a second time.
Eigen::VectorXd subtract_prior(const PriorMap& map, const InheritedPrior& pr, Eigen::MatrixXd* Lambda) {
  Eigen::VectorXd g = Eigen::VectorXd::Zero(Lambda->rows());
  if (map.prior_pos.empty()) return g;
  const auto rows = static_cast<Eigen::Index>(map.filter_pos.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(rows, static_cast<Eigen::Index>(map.prior_pos.size()));
  for (size_t e = 0; e < map.a_at.size(); ++e) A(map.a_at[e][0], map.a_at[e][1]) = map.a_value[e];
  const Eigen::MatrixXd P0 = A * select_block(pr.covariance, map.prior_pos) * A.transpose();
  const Eigen::MatrixXd L0 = floored_pseudo_inverse(P0, 1e-14);
  for (size_t a = 0; a < map.filter_pos.size(); ++a)
    for (size_t b = 0; b < map.filter_pos.size(); ++b)
      (*Lambda)(map.filter_pos[a], map.filter_pos[b]) -= L0(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b));
  const Eigen::VectorXd d = Eigen::Map<const Eigen::VectorXd>(map.prior_minus_post.data(), rows);
  const Eigen::VectorXd Ld = L0 * d;
  for (size_t a = 0; a < map.filter_pos.size(); ++a) g(map.filter_pos[a]) = Ld(static_cast<Eigen::Index>(a));
  return g;
}

// From the filter's columns to the export's, δu = T·δy: the identity but for a feature kept in
// inverse depth, whose six coordinates become its point X. What is left after the subtraction
// is the likelihood of this submap's own measurements, a function of X alone, so the map holds
// the anchor at its value, δ(θ, φ, ρ) = (∂X/∂(θ, φ, ρ))⁻¹·δX, linearised at the posterior.
void to_point_coordinates(const FilterState& st, const std::vector<long>& ids, const ExportColumns& c,
                          Eigen::MatrixXd* Lambda, Eigen::VectorXd* g) {
  const std::map<long, size_t> index = entry_index(st.layout);
  const Eigen::Index nf = static_cast<Eigen::Index>(c.cols.size());
  const Eigen::Index n = nf - (c.feature_cols - 3 * static_cast<Eigen::Index>(ids.size()));
  if (n == nf) return;
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(nf, n);
  for (size_t k = 0; k < ids.size(); ++k) {
    const Eigen::Index f0 = c.first_col[k], y0 = 3 * static_cast<Eigen::Index>(k);
    const MapEntry& e = st.layout.entries[index.at(ids[k])];
    if (e.kind == MapEntryKind::xyz) {
      T.block<3, 3>(f0, y0).setIdentity();
      continue;
    }
    Eigen::Matrix<double, 3, 6> J;
    inverse_depth_to_xyz(st.x.segment<6>(e.offset), &J);
    // Pseudo-inverse: at the poles of the ray's parametrisation ∂X/∂(θ, φ, ρ) is singular.
    T.block<3, 3>(f0, y0) = Eigen::Matrix3d(J.leftCols<3>()).completeOrthogonalDecomposition().pseudoInverse();
  }
  T.bottomRightCorner(nf - c.feature_cols, n - 3 * static_cast<Eigen::Index>(ids.size())).setIdentity();
  *Lambda = T.transpose() * *Lambda * T;
  *g = T.transpose() * *g;
}

// Rank-revealing square root: R = D^½ Vᵀ over the kept directions, then QR to upper form; the
// offset R·(μ_lik − μ_post) = −R·(RᵀR)⁺·g = −(R·Rᵀ)⁻¹·R·g (R has full row rank: its rows are the
// kept directions).
Eigen::MatrixXd rank_revealing_sqrt(const Eigen::MatrixXd& Lambda, const Eigen::VectorXd& g, double relative_floor,
                                    long* dropped, Eigen::VectorXd* offset) {
  const Eigen::Index n = Lambda.rows();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> el(0.5 * (Lambda + Lambda.transpose()));
  const double lmax = std::max(el.eigenvalues().maxCoeff(), 0.0);
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < n; ++i)
    if (el.eigenvalues()(i) > relative_floor * lmax) keep.push_back(i);
  *dropped = n - static_cast<Eigen::Index>(keep.size());
  Eigen::MatrixXd Rt(static_cast<Eigen::Index>(keep.size()), n);
  for (size_t k = 0; k < keep.size(); ++k)
    Rt.row(static_cast<Eigen::Index>(k)) = std::sqrt(el.eigenvalues()(keep[k])) * el.eigenvectors().col(keep[k]).transpose();
  *offset = Eigen::VectorXd();
  if (Rt.rows() == 0) return Eigen::MatrixXd(0, n);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(Rt);
  Eigen::MatrixXd R = qr.matrixQR().topRows(std::min(Rt.rows(), n)).triangularView<Eigen::Upper>();
  *offset = -(R * R.transpose()).ldlt().solve(R * g);
  if (!offset->allFinite()) offset->setZero(R.rows());
  return R;
}

}  // namespace

ExportCopy export_copy(const Filter& filter, const std::vector<long>& leave_out, const InheritedPrior& prior,
                       bool keep_inherited_inverse_depth) {
  ExportCopy out;
  out.filter = filter.clone();
  Filter& post = *out.filter;
  std::vector<long> present;
  for (const long id : leave_out)
    for (const MapEntry& e : post.state().layout.entries)
      if (e.id == id) present.push_back(id);
  if (!present.empty()) post.delete_features(present);
  std::set<long> kept;
  if (keep_inherited_inverse_depth)
    for (const InheritedPrior::Entry& p : prior.features)
      if (p.inverse_depth) kept.insert(p.id);
  std::vector<long> id_entries;
  std::vector<long>& unconvertible = out.unconvertible_deleted;
  for (const MapEntry& e : post.state().layout.entries) {
    if (e.kind != MapEntryKind::inverse_depth) continue;
    if (!kept.count(e.id)) {
      id_entries.push_back(e.id);
    } else {
      const double rho = post.state().x(e.offset + 2);
      if (!(rho > 0.0) || !std::isfinite(rho)) unconvertible.push_back(e.id);
    }
  }
  for (long id : id_entries) {
    FeatureStatus st = post.convert_to_xyz(id, false);
    if (!st.ok) st = post.convert_to_xyz(id, true);
    if (!st.ok) unconvertible.push_back(id);
  }
  if (!unconvertible.empty()) post.delete_features(unconvertible);
  for (long id : id_entries)
    if (std::find(unconvertible.begin(), unconvertible.end(), id) == unconvertible.end())
      out.converted_from_inverse_depth.push_back(id);
  return out;
}

Eigen::MatrixXd export_sqrt_information(const Filter& post, const std::vector<long>& ids, const InheritedPrior& prior,
                                        bool start_velocity_in_state, const InformationExportOptions& options,
                                        long* dropped, Eigen::VectorXd* offset) {
  const FilterState& st = post.state();
  const ExportColumns c = export_columns(st, ids, start_velocity_in_state, options.handoff_velocity);
  // Posterior information through the eigen-decomposition (P can be near singular).
  Eigen::MatrixXd Lambda = floored_pseudo_inverse(select_block(post.covariance(), c.cols), 1e-14);
  // Minus the prior on what was inherited and is still present, in the filter's columns.
  Eigen::VectorXd g = subtract_prior(map_prior(st, ids, c, prior, start_velocity_in_state), prior, &Lambda);
  to_point_coordinates(st, ids, c, &Lambda, &g);
  return rank_revealing_sqrt(Lambda, g, options.relative_eigen_floor, dropped, offset);
}

bool end_pose_sqrt_information(const Filter& post, Eigen::MatrixXd* R) {
  const Eigen::Index c = post.state().layout.camera_offset();
  const Eigen::Matrix<double, 6, 6> P_pose = post.covariance().block<6, 6>(c, c);
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> cov(P_pose);
  if (cov.info() != Eigen::Success || !P_pose.allFinite()) return false;
  const Eigen::Matrix<double, 6, 6> Linv = cov.matrixL().solve(Eigen::Matrix<double, 6, 6>::Identity());
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> info(Linv.transpose() * Linv);
  if (info.info() != Eigen::Success) return false;
  *R = info.matrixU();
  return true;
}

}  // namespace srslam
