#include "common/chi_squared.hpp"

#include <math.h>  // lgamma_r

#include <cmath>
#include <limits>

namespace srslam {

namespace {

// ln Γ(a). std::lgamma also writes the global signgam, a data race when the tracker and the
// global layer's χ² gate ask at the same time (ThreadSanitizer found it); lgamma_r gives the
// same value and keeps the sign to itself.
double log_gamma(double a) {
  int sign = 0;
  return lgamma_r(a, &sign);
}

// P(a, x) by its power series, which converges quickly for x < a + 1 ...
double lower_gamma_series(double a, double x) {
  double term = 1.0 / a, sum = term;
  for (int n = 1; n < 100000; ++n) {
    term *= x / (a + n);
    sum += term;
    if (std::abs(term) < std::abs(sum) * 1e-16) break;
  }
  return sum * std::exp(-x + a * std::log(x) - log_gamma(a));
}

// ... and Q(a, x) = 1 − P(a, x) by Legendre's continued fraction (modified Lentz) otherwise,
// where the series would need too many terms.
double upper_gamma_fraction(double a, double x) {
  const double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 100000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double step = d * c;
    h *= step;
    if (std::abs(step - 1.0) < 1e-16) break;
  }
  return std::exp(-x + a * std::log(x) - log_gamma(a)) * h;
}

}  // namespace

double chi_squared_cdf(double x, double dof) {
  if (!(x > 0)) return 0.0;
  const double a = 0.5 * dof, y = 0.5 * x;
  return y < a + 1.0 ? lower_gamma_series(a, y) : 1.0 - upper_gamma_fraction(a, y);
}

double chi_squared_quantile(double probability, double dof) {
  if (!(probability > 0 && probability < 1) || !(dof > 0)) return std::numeric_limits<double>::quiet_NaN();
  // Bracket, then bisect: the cdf is monotone, and 200 halvings reach the last bit.
  double lo = 0.0, hi = dof + 10.0 * std::sqrt(2.0 * dof) + 10.0;
  while (chi_squared_cdf(hi, dof) < probability) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-14 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (chi_squared_cdf(mid, dof) < probability ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace srslam
