#pragma once
// χ² quantiles and tail probabilities: the gates of the front end and the global layer, and
// the consistency bounds of the NEES experiments. The gate values are computed, never typed in
// from a table, so a changed probability or dimension cannot silently use a stale constant.
namespace srslam {

// P(X ≤ x) for X ~ χ²(dof): the regularised lower incomplete gamma P(dof/2, x/2).
// dof > 0; returns 0 for x ≤ 0.
double chi_squared_cdf(double x, double dof);

// The x with chi_squared_cdf(x, dof) = probability, for 0 < probability < 1, to about 1e-12
// relative. Returns NaN outside that range or for dof ≤ 0.
double chi_squared_quantile(double probability, double dof);

}  // namespace srslam
