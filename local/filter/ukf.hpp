#pragma once
#include <memory>
// The plain UKF, the paper's O(N³) baseline: a dense covariance, and a (semidefinite-safe)
// Cholesky factorisation after every step for the next sigma points. The upper factor in
// the same state order makes its sigma points those of the SRUKF.
#include "local/filter/unscented_filter.hpp"

namespace srslam {

class UkfFilter final : public UnscentedFilter {
 public:
  UkfFilter(const PinholeRadTanCamera& camera, const FilterOptions& options)
      : UnscentedFilter("ukf", camera, options) {}
  Eigen::MatrixXd covariance() const override { return P_; }
  Eigen::MatrixXd marginal_covariance(Eigen::Index offset, Eigen::Index dim) const override {
    return P_.block(offset, offset, dim, dim);
  }
  std::unique_ptr<Filter> clone() const override { return std::make_unique<UkfFilter>(*this); }
  void restore(const Filter& snapshot) override { *this = dynamic_cast<const UkfFilter&>(snapshot); }
  void initialise(const FilterState& state, const Eigen::MatrixXd& covariance) override;
  FeatureStatus add_inverse_depth_features(const std::vector<NewFeature>& features, bool central) override;
  FeatureStatus delete_features(const std::vector<long>& ids) override;
  FeatureStatus convert_to_xyz(long id, bool central) override;

 protected:
  const Eigen::MatrixXd& sigma_factor() const override { return S_; }
  bool predict_covariance(const PropagatedCameras& cams, const SigmaWeights& w, std::string* why) override;
  bool update_state(const MeasurementDeviations& d, const SigmaWeights& w, const Eigen::VectorXd& innovation,
                    std::string* why) override;

 private:
  // Takes P_new (and its factor) only if it factors.
  bool accept(Eigen::MatrixXd P_new, std::string* why);
  Eigen::MatrixXd P_, S_;
};

}  // namespace srslam
