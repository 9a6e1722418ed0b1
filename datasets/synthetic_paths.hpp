#pragma once
// Closed camera paths for the loop scenarios, parametrised by arc length so the camera moves
// at a constant speed whatever the shape.
#include <Eigen/Core>
#include <functional>
#include <vector>

namespace srslam {

class ClosedPath {
 public:
  // curve(u) for u in [0, 1) traces the loop once in the horizontal plane (z ignored).
  explicit ClosedPath(const std::function<Eigen::Vector2d(double)>& curve, int samples = 20000);

  double length_m() const { return cumulative_.back(); }
  // Position and unit tangent at arc length s (any real s; wraps around the loop).
  Eigen::Vector2d position(double s_m) const;
  Eigen::Vector2d tangent(double s_m) const;

 private:
  std::vector<Eigen::Vector2d> points_;
  std::vector<double> cumulative_;
};

ClosedPath make_circle_path(double radius_m);
// Lemniscate of Gerono: two lobes of half-width `half_width_m`, crossing itself at the origin.
ClosedPath make_figure_eight_path(double half_width_m);

}  // namespace srslam
