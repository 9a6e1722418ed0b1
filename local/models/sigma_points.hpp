#pragma once
// Sigma-point weights (docs/algorithm.md §2). Every scheme here has √(2W_i)·γ = 1, which the
// structured predict relies on: the map rows of the paired deviations are exactly S_mm.
#include <string>

namespace srslam {

enum class SigmaSchemeKind {
  paper,     // W0 = 1 − L/3, Wi = 1/6, γ = √3 (Holmes et al.; W0 ≪ 0 at SLAM sizes)
  scaled,    // van der Merwe (α, β, κ)
  cubature,  // W0 = 0, Wi = 1/(2L), γ = √L
  central,   // paper's γ and Wi, covariance about the central point (Julier): no W0 term
};

struct SigmaScheme {
  // The default was chosen from `srslam nees` (docs/results.md, "Consistency"): the central form had no
  // failure, recovery or refused operation in 50 × 500 runs of both scenarios.
  SigmaSchemeKind kind = SigmaSchemeKind::central;
  double alpha = 1.0, beta = 0.0, kappa = 0.0;  // scaled only
};

struct SigmaWeights {
  double gamma = 0;      // spread: χ±i = x ± γ S_iᵀ
  double w_mean0 = 0;    // weight of the central point in the mean
  double w_cov0 = 0;     // weight of the central point's outer product (0 for central)
  double w_i = 0;        // weight of every other point
  bool about_central = false;  // deviations taken about χ0 instead of the mean
};

SigmaWeights sigma_weights(const SigmaScheme& scheme, long dimension);

// "paper", "scaled", "cubature", "central"; throws InputError listing them otherwise.
SigmaScheme parse_sigma_scheme(const std::string& name);
std::string sigma_scheme_name(const SigmaScheme& scheme);

}  // namespace srslam
