// χ² quantiles against published table values (to all printed digits), the cdf round trip,
// and the Wilson–Hilferty approximation at large degrees of freedom.
#include <gtest/gtest.h>

#include <cmath>

#include "common/chi_squared.hpp"

namespace srslam {
namespace {

TEST(ChiSquared, QuantilesMatchTableValues) {
  // Two degrees of freedom have the closed form −2 ln(1 − p); the others are the standard
  // reference values (the tables print their leading digits).
  EXPECT_NEAR(chi_squared_quantile(0.95, 1), 3.841458820694124, 1e-10);
  EXPECT_NEAR(chi_squared_quantile(0.95, 2), -2 * std::log(0.05), 1e-10);
  EXPECT_NEAR(chi_squared_quantile(0.99, 7), 18.47530690658236, 1e-9);
  EXPECT_NEAR(chi_squared_quantile(0.999, 2), -2 * std::log(0.001), 1e-9);
  EXPECT_NEAR(chi_squared_quantile(0.5, 1), 0.454936423119572, 1e-10);
  EXPECT_NEAR(chi_squared_quantile(0.025, 6), 1.237344245791203, 1e-10);
}

TEST(ChiSquared, CdfInvertsQuantile) {
  for (double dof : {1.0, 2.0, 6.0, 30.0, 300.0, 3000.0})
    for (double p : {1e-6, 0.025, 0.5, 0.975, 0.999999}) {
      const double x = chi_squared_quantile(p, dof);
      EXPECT_NEAR(chi_squared_cdf(x, dof), p, 1e-11 + 1e-9 * p) << "dof " << dof << " p " << p;
    }
}

TEST(ChiSquared, AgreesWithWilsonHilfertyAtLargeDof) {
  // x ≈ k (1 − 2/(9k) + z √(2/(9k)))³, accurate to about 1e-4 relative at k = 300.
  const double k = 300, z = 1.959963984540054;
  const double c = 2.0 / (9.0 * k);
  EXPECT_NEAR(chi_squared_quantile(0.975, k), k * std::pow(1 - c + z * std::sqrt(c), 3), 0.05);
  EXPECT_NEAR(chi_squared_quantile(0.025, k), k * std::pow(1 - c - z * std::sqrt(c), 3), 0.05);
  // The NEES bounds of 50 runs of a 6-DoF pose, as the consistency experiment uses them.
  EXPECT_NEAR(chi_squared_quantile(0.025, k) / 50, 5.08, 0.005);
  EXPECT_NEAR(chi_squared_quantile(0.975, k) / 50, 7.00, 0.005);
}

TEST(ChiSquared, RejectsMeaninglessArguments) {
  EXPECT_TRUE(std::isnan(chi_squared_quantile(0.0, 2)));
  EXPECT_TRUE(std::isnan(chi_squared_quantile(1.0, 2)));
  EXPECT_TRUE(std::isnan(chi_squared_quantile(0.5, 0)));
  EXPECT_TRUE(std::isnan(chi_squared_quantile(std::nan(""), 2)));
  EXPECT_EQ(chi_squared_cdf(-1.0, 2), 0.0);
}

}  // namespace
}  // namespace srslam
