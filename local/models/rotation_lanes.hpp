#pragma once
// Exp and Log of SO(3) for many sigma points at once, written so that a loop over lanes
// compiles to SIMD code. A sigma-point step evaluates thousands of small rotations; with
// std::sin and std::atan2 each one is a chain of dependent library calls (measured: the
// predict's 2(N + 6) camera propagations ran at about one instruction per cycle). Here the
// coefficients of Rodrigues' formula and of the logarithm are power series in the squared
// angle, so every lane runs the same straight-line FMAs and needs neither a square root nor
// a call. Lanes outside the series' range are reported, and the caller redoes them with SO3.
//
// Each series is cut where its next term is below 1e-19 relative on its whole range, so the
// results differ from SO3::exp and SO3::log by rounding only.
#include <cstddef>

namespace srslam {
namespace rotation_lanes {

// Lanes per batch: one AVX-512 register of doubles, two of AVX2.
constexpr int kLanes = 8;

// Squared rotation angle up to which the exponential's series is used (θ ≤ 1 rad).
constexpr double kExpMaxAngle2 = 1.0;
// The logarithm works on t = tan(θ/2); t² ≤ 0.0652 is θ ≤ 0.5 rad, and cos θ > 0 there.
constexpr double kLogMaxHalfTangent2 = 0.0652;

namespace detail {

template <size_t K>
struct Series {
  double c[K];
};

constexpr double factorial(int n) { return n <= 1 ? 1.0 : n * factorial(n - 1); }

// sin θ / θ = Σ (−1)^k θ^{2k} / (2k + 1)!: at θ² = 1 the term k = 11 is 4e-23.
constexpr Series<11> sinc_series() {
  Series<11> s{};
  for (int k = 0; k < 11; ++k) s.c[k] = (k % 2 ? -1.0 : 1.0) / factorial(2 * k + 1);
  return s;
}

// (1 − cos θ) / θ² = Σ (−1)^k θ^{2k} / (2k + 2)!: at θ² = 1 the term k = 11 is 4e-24.
constexpr Series<11> versine_series() {
  Series<11> s{};
  for (int k = 0; k < 11; ++k) s.c[k] = (k % 2 ? -1.0 : 1.0) / factorial(2 * k + 2);
  return s;
}

// atan(t) / t = Σ (−1)^k t^{2k} / (2k + 1): at t² = 0.0652 the term k = 14 is 9e-19.
constexpr Series<14> arctan_ratio_series() {
  Series<14> s{};
  for (int k = 0; k < 14; ++k) s.c[k] = (k % 2 ? -1.0 : 1.0) / (2 * k + 1);
  return s;
}

template <size_t K>
inline double horner(const Series<K>& s, double x) {
  double p = s.c[K - 1];
  for (size_t k = K - 1; k-- > 0;) p = p * x + s.c[k];
  return p;
}

}  // namespace detail

// R = Exp(w) as 9 entries, row-major, for one lane: R = I + a[w]× + b(wwᵀ − θ²I) with
// a = sin θ/θ and b = (1 − cos θ)/θ². Returns false when θ is outside the series' range
// (R is then meaningless and the caller must use SO3::exp).
inline bool exp_lane(double w0, double w1, double w2, double R[9]) {
  static constexpr detail::Series<11> kSinc = detail::sinc_series();
  static constexpr detail::Series<11> kVersine = detail::versine_series();
  const double s0 = w0 * w0, s1 = w1 * w1, s2 = w2 * w2;
  const double theta2 = s0 + s1 + s2;
  const double a = detail::horner(kSinc, theta2);
  const double b = detail::horner(kVersine, theta2);
  const double b01 = b * w0 * w1, b02 = b * w0 * w2, b12 = b * w1 * w2;
  R[0] = 1.0 - b * (s1 + s2);
  R[1] = b01 - a * w2;
  R[2] = b02 + a * w1;
  R[3] = b01 + a * w2;
  R[4] = 1.0 - b * (s0 + s2);
  R[5] = b12 - a * w0;
  R[6] = b02 - a * w1;
  R[7] = b12 + a * w0;
  R[8] = 1.0 - b * (s0 + s1);
  return theta2 <= kExpMaxAngle2;
}

// w = Log(M) for one lane, M a rotation as 9 entries, row-major. With v = vee(M − Mᵀ)
// = 2 sin θ·n and cos θ from the trace, θ = 2 atan(t) where t = sin θ/(1 + cos θ), so
// w = (θ / 2 sin θ)·v = atan(t)/t · v/(1 + cos θ): one division and a series in t².
// Returns false outside the series' range (the caller must use SO3::log).
inline bool log_lane(const double M[9], double w[3]) {
  static constexpr detail::Series<14> kArctan = detail::arctan_ratio_series();
  const double v0 = M[7] - M[5], v1 = M[2] - M[6], v2 = M[3] - M[1];
  const double one_plus_cos = 0.5 * (M[0] + M[4] + M[8] + 1.0);
  const double q = 1.0 / one_plus_cos;
  const double sin2 = 0.25 * (v0 * v0 + v1 * v1 + v2 * v2);
  const double t2 = sin2 * q * q;
  const double f = q * detail::horner(kArctan, t2);
  w[0] = f * v0;
  w[1] = f * v1;
  w[2] = f * v2;
  return one_plus_cos > 1.0 && t2 <= kLogMaxHalfTangent2;
}

// C = A·B for 3×3 matrices as 9 entries, row-major.
inline void multiply3(const double A[9], const double B[9], double C[9]) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

}  // namespace rotation_lanes
}  // namespace srslam
