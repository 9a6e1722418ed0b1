#include "apps/experiments/filter_experiment.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <map>
#include <random>

#include "common/error.hpp"
#include "common/so3.hpp"
#include "local/filter/camera_pose.hpp"

namespace srslam {

ExperimentStart build_xyz_start(const Dataset& data, const XyzMapOptions& o) {
  if (data.groundtruth.size() < 2) throw InputError("experiment: the dataset needs at least 2 frames");
  std::map<long, long> frames_seen;
  for (const Observation& ob : data.observations) ++frames_seen[ob.landmark_id];
  std::map<long, Eigen::Vector3d> truth;
  for (const Landmark& l : data.landmarks) truth[l.id] = l.position;
  for (const Landmark& k : data.known_points) frames_seen.erase(k.id);
  std::vector<std::pair<long, long>> ranked;  // (frames seen, id)
  for (const auto& [id, n] : frames_seen)
    if (truth.count(id)) ranked.push_back({n, id});
  std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  });
  if (ranked.size() > o.feature_count) ranked.resize(o.feature_count);

  ExperimentStart s;
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (const auto& [n, id] : ranked) {
    MapEntry e;
    e.id = id;
    e.kind = MapEntryKind::xyz;
    e.offset = s.state.layout.map_dim();
    s.state.layout.entries.push_back(e);
    s.feature_ids.push_back(id);
  }
  const Eigen::Index N = s.state.layout.state_dim(), c = s.state.layout.camera_offset();
  s.state.x.setZero(N);
  s.covariance.setZero(N, N);
  for (size_t k = 0; k < s.feature_ids.size(); ++k) {
    const Eigen::Index off = s.state.layout.entries[k].offset;
    s.state.x.segment<3>(off) = truth[s.feature_ids[k]] + o.prior_sigma_m * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
    s.covariance.block<3, 3>(off, off) = o.prior_sigma_m * o.prior_sigma_m * Eigen::Matrix3d::Identity();
  }
  const StampedPose& g0 = data.groundtruth[0];
  const StampedPose& g1 = data.groundtruth[1];
  const double dt = g1.timestamp_s - g0.timestamp_s;
  const Eigen::Matrix3d R0 = g0.orientation.toRotationMatrix(), R1 = g1.orientation.toRotationMatrix();
  s.state.R_E = R0;
  s.state.x.segment<3>(c + kCamPos) = g0.position;
  s.state.x.segment<3>(c + kCamVel) = R0.transpose() * (g1.position - g0.position) / dt;
  s.state.x.segment<3>(c + kCamAngVel) = SO3(R0.transpose() * R1).log() / dt;
  const double sig[4] = {o.camera_sigma_pos_m, o.camera_sigma_rot_rad, o.camera_sigma_vel_mps,
                         o.camera_sigma_angvel_radps};
  for (int b = 0; b < 4; ++b) s.covariance.block<3, 3>(c + 3 * b, c + 3 * b) = sig[b] * sig[b] * Eigen::Matrix3d::Identity();
  return s;
}

FrameMeasurements frame_measurements(const Dataset& data, long frame, const MapLayout& layout, size_t max_observed) {
  std::map<long, size_t> entry_of;
  for (size_t k = 0; k < layout.entries.size(); ++k) entry_of[layout.entries[k].id] = k;
  std::map<long, Eigen::Vector3d> known;
  for (const Landmark& k : data.known_points) known[k.id] = k.position;
  FrameMeasurements m;
  std::vector<Eigen::Vector2d> z;
  const auto [lo, hi] = data.observations_of_frame(frame);
  for (size_t i = lo; i < hi && m.targets.size() < max_observed; ++i) {
    const Observation& ob = data.observations[i];
    MeasurementTarget t;
    if (known.count(ob.landmark_id)) {
      t.kind = MeasurementTarget::Kind::known_point;
      t.known_point = known[ob.landmark_id];
    } else if (entry_of.count(ob.landmark_id)) {
      t.entry = entry_of[ob.landmark_id];
    } else {
      continue;
    }
    m.targets.push_back(t);
    z.push_back(ob.uv);
  }
  m.z.resize(2 * static_cast<Eigen::Index>(z.size()));
  for (size_t k = 0; k < z.size(); ++k) m.z.segment<2>(2 * static_cast<Eigen::Index>(k)) = z[k];
  return m;
}

double camera_pose_nees(const Filter& filter, const StampedPose& truth) {
  const FilterState& s = filter.state();
  const Eigen::Index c = s.layout.camera_offset();
  const SE3 T_B_C = camera_pose(s);
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = truth.position - T_B_C.translation();
  e.tail<3>() = SO3(T_B_C.rotation().matrix().transpose() * truth.orientation.toRotationMatrix()).log();
  const Eigen::Matrix<double, 6, 6> P = filter.marginal_covariance(c, 6);
  return e.dot(P.ldlt().solve(e));
}

double relative_mean_difference(const Filter& a, const Filter& b) {
  return (a.mean() - b.mean()).norm() / b.mean().norm();
}

double relative_covariance_difference(const Filter& a, const Filter& b) {
  const Eigen::MatrixXd Pb = b.covariance();
  return (a.covariance() - Pb).norm() / Pb.norm();
}

}  // namespace srslam
