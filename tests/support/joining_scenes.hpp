#pragma once
// Synthetic submaps for the joining tests: made-up exported informations with their draws, and
// a monocular loop of submaps whose truth is known, with the pose graph's estimate of it.
#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <vector>

#include "common/sim3.hpp"
#include "common/submap.hpp"
#include "global/mapper/global_mapper.hpp"
#include "global/joining/submap_joining.hpp"
#include "tests/support/numeric_support.hpp"

namespace srslam {

inline Eigen::VectorXd normal_vector(std::mt19937_64& rng, Eigen::Index n) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::VectorXd v(n);
  for (Eigen::Index k = 0; k < n; ++k) v(k) = g(rng);
  return v;
}

inline SO3 random_rotation(std::mt19937_64& rng) { return SO3::exp(normal_vector(rng, 3)); }

// A covariance correlated in every entry, one draw from it, and its upper square-root
// information R (RᵀR = Σ⁻¹): what a filter's export looks like, made up.
struct CorrelatedError {
  Eigen::VectorXd draw;
  Eigen::MatrixXd sqrt_information;
};

inline CorrelatedError correlated_error(std::mt19937_64& rng, Eigen::Index n, double sigma) {
  Eigen::MatrixXd A(n, n);
  for (Eigen::Index j = 0; j < n; ++j) A.col(j) = normal_vector(rng, n);
  const Eigen::MatrixXd cov = sigma * sigma * (A * A.transpose() / double(n) + 0.3 * Eigen::MatrixXd::Identity(n, n));
  const Eigen::LLT<Eigen::MatrixXd> llt(cov);
  Eigen::MatrixXd info = llt.solve(Eigen::MatrixXd::Identity(n, n));
  info = 0.5 * (info + info.transpose());
  return {llt.matrixL() * normal_vector(rng, n), Eigen::LLT<Eigen::MatrixXd>(info).matrixU()};
}

// The record's convention: X_true = X̂ + δX, r_true = r̂ + δr, R_true = R̂·Exp(δφ).
inline void fill_submap(Submap* s, const std::vector<long>& ids, const std::vector<Eigen::Vector3d>& true_base,
                        const SE3& true_end, const Eigen::VectorXd& delta) {
  s->features.clear();
  for (std::size_t q = 0; q < ids.size(); ++q)
    s->features.push_back({ids[q], true_base[q] - delta.segment<3>(3 * q), false});
  const Eigen::Index p = 3 * static_cast<Eigen::Index>(ids.size());
  s->end_pose_base = SE3(true_end.rotation() * SO3::exp(-delta.segment<3>(p + 3)),
                         true_end.translation() - delta.segment<3>(p));
}

inline SE3 rigid_part(const Sim3& T) { return SE3(T.rotation(), T.translation()); }

inline double relative_max_diff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return max_abs_diff(a, b) / std::max(b.cwiseAbs().maxCoeff(), 1e-300);
}

inline JoiningOptions tight_options() {
  JoiningOptions o;
  o.solver.max_iterations = 100;
  o.function_tolerance = 1e-16;
  o.parameter_tolerance = 1e-16;
  o.gradient_tolerance = 1e-16;
  o.handoff_log_scale_sigma = 1e-6;  // the hand-off of one filter's exact information keeps the units
  return o;
}

struct LoopScene {
  std::vector<Sim3> truth;  // T_W_B per submap id
  std::map<long, Eigen::Vector3d> landmarks;
  std::vector<Submap> submaps;
};

// Bases on a circle of radius 10 m, turning with it, their scale drifting by up to e^±0.3;
// each submap owns 12 points 2–4 base units in front, sees its predecessor's too (the
// hand-off), and the last one sees the first one's (the loop). Noise: 2 cm world-equivalent
// per point (twice that in depth), 1 cm and 3 mrad on the end pose; the last end pose leads
// nowhere (no next base).
inline LoopScene make_loop(int n, double noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  LoopScene scene;
  std::vector<Sim3> raw;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * kPi * k / n;
    raw.emplace_back(SO3::exp(Eigen::Vector3d(0.05 * std::sin(a), 0.1 * std::cos(a), a)),
                     Eigen::Vector3d(10 * std::cos(a), 10 * std::sin(a), 0.5 * std::sin(3 * a)), std::exp(0.3 * std::sin(a)));
  }
  for (const Sim3& T : raw) scene.truth.push_back(raw[0].inverse() * T);  // first base at the origin
  std::uniform_real_distribution<double> lateral(-1.5, 1.5), depth(2.0, 4.0);
  for (int k = 0; k < n; ++k)
    for (int q = 0; q < 12; ++q)
      scene.landmarks[100 * k + q] = scene.truth[k] * Eigen::Vector3d(lateral(rng), lateral(rng), depth(rng));
  for (int k = 0; k < n; ++k) {
    const Sim3& T = scene.truth[k];
    const double s = T.scale();
    std::vector<long> ids;
    for (const int owner : {k - 1, k, k == n - 1 ? 0 : -1}) {
      if (owner < 0) continue;
      for (int q = 0; q < 12; ++q) ids.push_back(100 * owner + q);
    }
    const Eigen::Index p = 3 * static_cast<Eigen::Index>(ids.size());
    Eigen::VectorXd sigma(p + 6);
    for (Eigen::Index q = 0; q < p / 3; ++q) sigma.segment<3>(3 * q) << 0.02 / s, 0.02 / s, 0.04 / s;
    sigma.segment<6>(p) << 0.01 / s, 0.01 / s, 0.01 / s, 0.003, 0.003, 0.003;
    const Eigen::VectorXd delta = noise * sigma.cwiseProduct(normal_vector(rng, p + 6));
    std::vector<Eigen::Vector3d> base;
    for (const long id : ids) base.push_back(T.inverse() * scene.landmarks[id]);
    const Sim3 next = k + 1 < n ? scene.truth[k + 1] : T * Sim3(SO3::exp(Eigen::Vector3d(0, 0, 0.3)), Eigen::Vector3d(1, 0, 0), 1.0);
    Submap sub;
    sub.id = k;
    sub.previous_id = k - 1;
    fill_submap(&sub, ids, base, rigid_part(T.inverse() * next), delta);
    for (std::size_t q = 0; q < ids.size(); ++q) sub.features[q].inherited = ids[q] / 100 == k - 1;
    sub.sqrt_information = sigma.cwiseInverse().asDiagonal();
    scene.submaps.push_back(sub);
  }
  return scene;
}

struct Estimate {
  std::map<long, Sim3> bases;
  std::map<long, Eigen::Vector3d> landmarks;
};

inline Estimate pose_graph_estimate(const LoopScene& scene, long* loops_closed) {
  GlobalMapper mapper;
  for (const Submap& s : scene.submaps) mapper.add_submap(s);
  Estimate e;
  for (const Submap& s : scene.submaps) e.bases[s.id] = *mapper.base_pose(s.id);
  for (const WorldLandmark& l : mapper.world_landmarks()) e.landmarks[l.id] = l.position_world;
  *loops_closed = mapper.stats().loops_closed;
  return e;
}

struct Errors {
  double position = 0, rotation = 0, log_scale = 0, landmark = 0;  // RMS
};

inline Errors errors_of(const LoopScene& scene, const std::map<long, Sim3>& bases, const std::map<long, Eigen::Vector3d>& landmarks) {
  Errors e;
  for (std::size_t k = 0; k < scene.truth.size(); ++k) {
    const Sim3& T = bases.at(static_cast<long>(k));
    e.position += (T.translation() - scene.truth[k].translation()).squaredNorm();
    e.rotation += (scene.truth[k].rotation().inverse() * T.rotation()).log().squaredNorm();
    e.log_scale += std::pow(std::log(T.scale() / scene.truth[k].scale()), 2);
  }
  for (const auto& [id, X] : scene.landmarks) e.landmark += (landmarks.at(id) - X).squaredNorm();
  const double n = static_cast<double>(scene.truth.size());
  return {std::sqrt(e.position / n), std::sqrt(e.rotation / n), std::sqrt(e.log_scale / n),
          std::sqrt(e.landmark / static_cast<double>(scene.landmarks.size()))};
}

}  // namespace srslam
