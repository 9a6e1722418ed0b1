#include "local/features/one_point_ransac.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <random>

#include "common/chi_squared.hpp"
#include "local/models/measurement_model.hpp"

namespace srslam {

namespace {

// h(x) of one target at the filter's mean: Civera's hypotheses are judged by the mean of the
// partially updated state, not by its sigma points.
bool predict_at_mean(const Filter& f, const MeasurementTarget& t, Eigen::Vector2d* uv) {
  const FilterState& s = f.state();
  const Eigen::Index c = s.layout.camera_offset();
  const CameraPose pose{s.x.segment<3>(c + kCamPos), s.x.segment<3>(c + kCamRot)};
  if (t.kind == MeasurementTarget::Kind::known_point)
    return predict_pixel(f.camera(), s.R_E, pose, MapEntryKind::xyz, t.known_point.data(), uv);
  if (t.entry >= s.layout.entries.size()) return false;
  const MapEntry& e = s.layout.entries[t.entry];
  return predict_pixel(f.camera(), s.R_E, pose, e.kind, s.x.data() + e.offset, uv);
}

}  // namespace

int hypotheses_needed(double eps, double p, int max_hypotheses) {
  if (!(eps > 0)) return max_hypotheses;
  if (eps >= 1) return 1;
  const double n = std::log(1 - p) / std::log(1 - eps);
  return std::clamp(static_cast<int>(std::ceil(n)), 1, max_hypotheses);
}

OnePointConsensus select_low_innovation_inliers(const Filter& filter, const PredictedMeasurements& predicted,
                                                const std::vector<size_t>& targets,
                                                const std::vector<Eigen::Vector2d>& z,
                                                const OnePointRansacOptions& o, uint64_t seed) {
  OnePointConsensus c;
  const size_t n = std::min(targets.size(), z.size());
  const auto all = [&] {
    c.low_innovation.clear();
    c.remaining.clear();
    for (size_t k = 0; k < n; ++k) c.low_innovation.push_back(k);
    c.skipped = true;
  };
  if (static_cast<int>(n) < o.min_matches) {
    all();
    return c;
  }
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  std::unique_ptr<Filter> work = filter.clone();
  const double th2 = o.inlier_threshold_px * o.inlier_threshold_px;
  std::vector<size_t> best, support;
  int wanted = o.max_hypotheses;
  for (int h = 0; h < wanted; ++h) {
    const size_t k = pick(rng);  // with replacement, as in the paper
    if (h > 0) work->restore(filter);
    ++c.hypotheses;
    const StepResult r = work->update({targets[k]}, z[k], StepForm::automatic);
    if (!r.ok) {
      ++c.hypothesis_failures;
      continue;
    }
    support.clear();
    for (size_t j = 0; j < n; ++j) {
      Eigen::Vector2d uv;
      if (targets[j] >= predicted.targets.size() || !predict_at_mean(*work, predicted.targets[targets[j]], &uv))
        continue;
      if ((z[j] - uv).squaredNorm() <= th2) support.push_back(j);
    }
    if (support.size() > best.size()) {
      best = support;
      wanted = std::min(o.max_hypotheses,
                        hypotheses_needed(static_cast<double>(best.size()) / static_cast<double>(n),
                                          o.success_probability, o.max_hypotheses));
    }
  }
  if (best.empty()) {
    // No hypothesis could be formed or none supported even its own match: the gate alone decides.
    all();
    return c;
  }
  c.low_innovation = best;
  std::vector<bool> in(n, false);
  for (size_t j : best) in[j] = true;
  for (size_t j = 0; j < n; ++j)
    if (!in[j]) c.remaining.push_back(j);
  return c;
}

std::vector<size_t> rescue_high_innovation_inliers(const PredictedMeasurements& after,
                                                   const std::vector<Eigen::Vector2d>& z,
                                                   const OnePointRansacOptions& o) {
  std::vector<size_t> rescued;
  const double gate = chi_squared_quantile(o.rescue_gate_probability, 2.0);
  for (size_t j = 0; j < z.size() && j < after.predictable.size(); ++j) {
    if (!after.predictable[j]) continue;
    const Eigen::Vector2d nu = z[j] - after.mean.segment<2>(2 * static_cast<Eigen::Index>(j));
    const Eigen::LDLT<Eigen::Matrix2d> S(after.innovation_covariance[j]);
    if (S.info() != Eigen::Success) continue;
    if (nu.dot(S.solve(nu)) <= gate) rescued.push_back(j);
  }
  return rescued;
}

}  // namespace srslam
