#pragma once
// Comparisons the numerical tests share.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace srslam {

constexpr double kPi = 3.14159265358979323846;

// A plain loop, not an Eigen reduction: with -march=native GCC 12 reports a false
// -Wmaybe-uninitialized inside the AVX-512 reduction kernels (GCC bug 105593).
template <typename A, typename B>
double max_abs_diff(const A& a, const B& b) {
  const auto d = (a - b).eval();
  double m = 0.0;
  for (Eigen::Index j = 0; j < d.cols(); ++j)
    for (Eigen::Index i = 0; i < d.rows(); ++i) m = std::max(m, std::abs(d(i, j)));
  return m;
}

// J·P·Jᵀ, J the central-difference Jacobian of y at x: the covariance of y(x) for x ~ N(x, P),
// linearised at x.
template <typename F>
Eigen::MatrixXd linearised_covariance(const F& y, const Eigen::VectorXd& x, const Eigen::MatrixXd& P,
                                      double step = 1e-6) {
  const Eigen::VectorXd y0 = y(x);
  Eigen::MatrixXd J(y0.size(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp(i) += step;
    xm(i) -= step;
    J.col(i) = (y(xp) - y(xm)) / (2 * step);
  }
  return J * P * J.transpose();
}

}  // namespace srslam
