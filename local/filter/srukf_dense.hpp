#pragma once
#include <memory>
// The general square-root UKF of van der Merwe and Wan: a dense QR of all the weighted
// deviations, O(N³) per predict. It is the oracle the structured filter is checked against.
#include "local/filter/unscented_filter.hpp"

namespace srslam {

class SrukfDenseFilter : public UnscentedFilter {
 public:
  SrukfDenseFilter(const PinholeRadTanCamera& camera, const FilterOptions& options,
                   std::string name = "srukf_dense")
      : UnscentedFilter(std::move(name), camera, options) {}
  Eigen::MatrixXd covariance() const override { return S_.transpose() * S_; }
  Eigen::MatrixXd marginal_covariance(Eigen::Index offset, Eigen::Index dim) const override {
    const auto cols = S_.block(0, offset, offset + dim, dim);
    return cols.transpose() * cols;
  }
  std::unique_ptr<Filter> clone() const override { return std::make_unique<SrukfDenseFilter>(*this); }
  void restore(const Filter& snapshot) override { *this = dynamic_cast<const SrukfDenseFilter&>(snapshot); }
  void initialise(const FilterState& state, const Eigen::MatrixXd& covariance) override;
  const Eigen::MatrixXd& factor() const { return S_; }
  FeatureStatus add_inverse_depth_features(const std::vector<NewFeature>& features, bool central) override;
  FeatureStatus delete_features(const std::vector<long>& ids) override;
  FeatureStatus convert_to_xyz(long id, bool central) override;

 protected:
  const Eigen::MatrixXd& sigma_factor() const override { return S_; }
  bool predict_covariance(const PropagatedCameras& cams, const SigmaWeights& w, std::string* why) override;
  bool update_state(const MeasurementDeviations& d, const SigmaWeights& w, const Eigen::VectorXd& innovation,
                    std::string* why) override;

  // S_y = qr([√W (ζ±i − ref); σ I]) with the W0 term: the factor of P_yy.
  bool innovation_factor(const MeasurementDeviations& d, const SigmaWeights& w, Eigen::MatrixXd* Sy,
                         std::string* why) const;

  Eigen::MatrixXd S_;
};

}  // namespace srslam
