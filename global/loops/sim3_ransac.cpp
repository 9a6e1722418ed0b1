#include "global/loops/sim3_ransac.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Geometry>

namespace srslam {
namespace {

// A candidate similarity as the affine pair it acts by: y = M·x + t with M = s·R.
struct Model {
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

// Three points fix a similarity only when they span a plane. sin of the angle between the two
// edges below 1e-4 is treated as a line: Umeyama would return a rotation about it that the
// sample does not determine.
bool spans_plane(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2) {
  const Eigen::Vector3d u = p1 - p0;
  const Eigen::Vector3d v = p2 - p0;
  const double uv = u.squaredNorm() * v.squaredNorm();
  return uv > 0.0 && u.cross(v).squaredNorm() > 1e-8 * uv;
}

bool fit(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b, const std::vector<int>& indices,
         Model* model) {
  const Eigen::Index n = static_cast<Eigen::Index>(indices.size());
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (Eigen::Index k = 0; k < n; ++k) {
    src.col(k) = b.col(indices[k]);
    dst.col(k) = a.col(indices[k]);
  }
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);  // dst ≈ T·src
  if (!T.allFinite()) return false;
  model->M = T.topLeftCorner<3, 3>();
  model->t = T.topRightCorner<3, 1>();
  return model->M.determinant() > 0.0;
}

// Inliers of a model, ascending, and their summed squared error for tie-breaking.
std::vector<int> inliers_of(const Model& m, const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b,
                            const std::vector<double>& threshold2, double* sum_squared) {
  std::vector<int> in;
  double sse = 0.0;
  for (Eigen::Index k = 0; k < a.cols(); ++k) {
    const double e2 = (a.col(k) - (m.M * b.col(k) + m.t)).squaredNorm();
    if (e2 <= threshold2[k]) {  // false for NaN: a non-finite point is never an inlier
      in.push_back(static_cast<int>(k));
      sse += e2;
    }
  }
  if (sum_squared != nullptr) *sum_squared = sse;
  return in;
}

bool options_valid(const Sim3RansacOptions& o) {
  const bool thresholds = std::isfinite(o.inlier_threshold_m) && o.inlier_threshold_m >= 0.0 &&
                          std::isfinite(o.inlier_threshold_per_depth) &&
                          o.inlier_threshold_per_depth >= 0.0 &&
                          (o.inlier_threshold_m > 0.0 || o.inlier_threshold_per_depth > 0.0);
  return thresholds && o.min_inliers >= 3 && o.max_iterations >= 1 && o.confidence > 0.0 &&
         o.max_refits >= 0;
}

// Samples still needed for a clean minimal sample with the given probability, at inlier ratio w.
long required_samples(double w, double confidence, long cap) {
  if (confidence >= 1.0) return cap;
  const double p_clean = w * w * w;
  if (p_clean >= 1.0) return 0;
  if (p_clean <= 0.0) return cap;
  const double need = std::ceil(std::log(1.0 - confidence) / std::log(1.0 - p_clean));
  return need < static_cast<double>(cap) ? static_cast<long>(need) : cap;
}

}  // namespace

const char* to_string(Sim3RansacStatus status) {
  switch (status) {
    case Sim3RansacStatus::kOk: return "ok";
    case Sim3RansacStatus::kInvalidInput: return "invalid input";
    case Sim3RansacStatus::kTooFewCorrespondences: return "too few correspondences";
    case Sim3RansacStatus::kTooFewInliers: return "too few inliers";
  }
  return "unknown";
}

Sim3RansacResult ransac_sim3(const Eigen::Matrix3Xd& points_a, const Eigen::Matrix3Xd& points_b,
                             const Sim3RansacOptions& options) {
  Sim3RansacResult result;
  if (points_a.cols() != points_b.cols() || !options_valid(options)) return result;
  const Eigen::Index n = points_a.cols();
  if (n < 3 || n < options.min_inliers) {
    result.status = Sim3RansacStatus::kTooFewCorrespondences;
    return result;
  }

  std::vector<double> threshold2(static_cast<std::size_t>(n));
  for (Eigen::Index k = 0; k < n; ++k) {
    const double depth = points_a.col(k).norm();
    const double thr = options.inlier_threshold_m + options.inlier_threshold_per_depth * depth;
    threshold2[k] = thr * thr;
  }

  std::mt19937_64 rng(options.seed);
  const auto draw = [&]() { return static_cast<int>(rng() % static_cast<std::uint64_t>(n)); };

  Model best;
  std::vector<int> best_inliers;
  double best_sse = std::numeric_limits<double>::infinity();
  long required = options.max_iterations;
  std::vector<int> sample(3);
  for (long it = 0; it < required; ++it) {
    sample[0] = draw();
    do sample[1] = draw(); while (sample[1] == sample[0]);
    do sample[2] = draw(); while (sample[2] == sample[0] || sample[2] == sample[1]);
    ++result.iterations;
    if (!spans_plane(points_b.col(sample[0]), points_b.col(sample[1]), points_b.col(sample[2])) ||
        !spans_plane(points_a.col(sample[0]), points_a.col(sample[1]), points_a.col(sample[2])))
      continue;
    Model m;
    if (!fit(points_a, points_b, sample, &m)) continue;
    double sse = 0.0;
    std::vector<int> in = inliers_of(m, points_a, points_b, threshold2, &sse);
    if (in.size() > best_inliers.size() || (in.size() == best_inliers.size() && sse < best_sse)) {
      best = m;
      best_sse = sse;
      best_inliers = std::move(in);
      required = std::min(required, required_samples(static_cast<double>(best_inliers.size()) / n,
                                                     options.confidence, options.max_iterations));
    }
  }

  // Refit on all inliers until the set they define stops changing; the model returned is
  // always the fit over exactly the inliers returned.
  Model model = best;
  std::vector<int> inliers = best_inliers;
  if (inliers.size() >= 3) {
    bool settled = false;
    for (int r = 0; r < options.max_refits && !settled; ++r) {
      Model refit;
      if (!fit(points_a, points_b, inliers, &refit)) break;
      model = refit;
      std::vector<int> next = inliers_of(model, points_a, points_b, threshold2, nullptr);
      settled = next == inliers || next.size() < 3;
      if (!settled) inliers = std::move(next);
    }
    Model last;
    if (!settled && options.max_refits > 0 && fit(points_a, points_b, inliers, &last)) model = last;
  }

  const double scale = std::cbrt(model.M.determinant());
  if (std::isfinite(scale) && scale > 0.0)
    result.T_A_B = Sim3(SO3::nearest(model.M / scale), model.t, scale);
  double sse = 0.0;
  for (const int k : inliers)
    sse += (points_a.col(k) - result.T_A_B * Eigen::Vector3d(points_b.col(k))).squaredNorm();
  result.rms_error_m = inliers.empty() ? 0.0 : std::sqrt(sse / static_cast<double>(inliers.size()));
  result.inliers = std::move(inliers);
  result.status = static_cast<int>(result.inliers.size()) >= options.min_inliers
                      ? Sim3RansacStatus::kOk
                      : Sim3RansacStatus::kTooFewInliers;
  return result;
}

}  // namespace srslam
