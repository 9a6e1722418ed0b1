#include "datasets/synthetic_paths.hpp"

#include <algorithm>
#include <cmath>

namespace srslam {

ClosedPath::ClosedPath(const std::function<Eigen::Vector2d(double)>& curve, int samples) {
  points_.reserve(static_cast<size_t>(samples) + 1);
  cumulative_.reserve(static_cast<size_t>(samples) + 1);
  for (int i = 0; i <= samples; ++i) {
    points_.push_back(curve(static_cast<double>(i % samples) / samples));
    cumulative_.push_back(i == 0 ? 0.0 : cumulative_.back() + (points_[i] - points_[i - 1]).norm());
  }
}

Eigen::Vector2d ClosedPath::position(double s_m) const {
  const double L = length_m();
  double s = std::fmod(s_m, L);
  if (s < 0) s += L;
  const size_t i = static_cast<size_t>(std::upper_bound(cumulative_.begin(), cumulative_.end(), s) -
                                       cumulative_.begin());
  const size_t hi = std::min(i, cumulative_.size() - 1), lo = hi - 1;
  const double span = cumulative_[hi] - cumulative_[lo];
  const double a = span > 0 ? (s - cumulative_[lo]) / span : 0.0;
  return (1 - a) * points_[lo] + a * points_[hi];
}

Eigen::Vector2d ClosedPath::tangent(double s_m) const {
  // Central difference over a few samples: smooth enough for the camera's heading, and the
  // heading is part of the ground truth, so it only has to be consistent, not analytic.
  const double h = 5.0 * length_m() / static_cast<double>(cumulative_.size());
  return (position(s_m + h) - position(s_m - h)).normalized();
}

ClosedPath make_circle_path(double radius_m) {
  return ClosedPath([radius_m](double u) {
    const double a = 2 * M_PI * u;
    return Eigen::Vector2d(radius_m * std::cos(a), radius_m * std::sin(a));
  });
}

ClosedPath make_figure_eight_path(double half_width_m) {
  return ClosedPath([half_width_m](double u) {
    const double t = 2 * M_PI * u;
    return Eigen::Vector2d(half_width_m * std::sin(t), half_width_m * std::sin(t) * std::cos(t));
  });
}

}  // namespace srslam
