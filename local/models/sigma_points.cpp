#include "local/models/sigma_points.hpp"

#include <cmath>

#include "common/error.hpp"

namespace srslam {

SigmaWeights sigma_weights(const SigmaScheme& s, long L) {
  SigmaWeights w;
  const double n = static_cast<double>(L);
  switch (s.kind) {
    case SigmaSchemeKind::paper:
    case SigmaSchemeKind::central:
      w.gamma = std::sqrt(3.0);
      w.w_i = 1.0 / 6.0;
      w.w_mean0 = 1.0 - n / 3.0;
      w.w_cov0 = s.kind == SigmaSchemeKind::paper ? w.w_mean0 : 0.0;
      w.about_central = s.kind == SigmaSchemeKind::central;
      break;
    case SigmaSchemeKind::scaled: {
      const double lambda = s.alpha * s.alpha * (n + s.kappa) - n;
      w.gamma = std::sqrt(n + lambda);
      w.w_i = 1.0 / (2.0 * (n + lambda));
      w.w_mean0 = lambda / (n + lambda);
      w.w_cov0 = w.w_mean0 + (1.0 - s.alpha * s.alpha + s.beta);
      break;
    }
    case SigmaSchemeKind::cubature:
      w.gamma = std::sqrt(n);
      w.w_i = 1.0 / (2.0 * n);
      w.w_mean0 = w.w_cov0 = 0.0;
      break;
  }
  return w;
}

SigmaScheme parse_sigma_scheme(const std::string& name) {
  SigmaScheme s;
  if (name == "paper") s.kind = SigmaSchemeKind::paper;
  else if (name == "scaled") s.kind = SigmaSchemeKind::scaled;
  else if (name == "cubature") s.kind = SigmaSchemeKind::cubature;
  else if (name == "central") s.kind = SigmaSchemeKind::central;
  else throw InputError("sigma scheme '" + name + "' unknown (known: paper, scaled, cubature, central)");
  return s;
}

std::string sigma_scheme_name(const SigmaScheme& s) {
  switch (s.kind) {
    case SigmaSchemeKind::paper: return "paper";
    case SigmaSchemeKind::scaled: return "scaled";
    case SigmaSchemeKind::cubature: return "cubature";
    case SigmaSchemeKind::central: return "central";
  }
  return "?";
}

}  // namespace srslam
