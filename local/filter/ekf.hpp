#pragma once
#include <memory>
// The EKF of the comparison, made efficient so the speed ratio is honest: predict touches
// only the camera rows and columns (O(N·c²)), the measurement Jacobian is used in its sparse
// form (camera plus one feature per 2-row block), and the covariance update is one
// symmetric rank-M product.
#include "local/filter/filter.hpp"

namespace srslam {

class EkfFilter final : public Filter {
 public:
  EkfFilter(const PinholeRadTanCamera& camera, const FilterOptions& options) : Filter("ekf", camera, options) {}
  Eigen::MatrixXd covariance() const override;
  Eigen::MatrixXd marginal_covariance(Eigen::Index offset, Eigen::Index dim) const override {
    return Eigen::MatrixXd(P_.block(offset, offset, dim, dim).selfadjointView<Eigen::Lower>());
  }
  std::unique_ptr<Filter> clone() const override { return std::make_unique<EkfFilter>(*this); }
  void restore(const Filter& snapshot) override { *this = dynamic_cast<const EkfFilter&>(snapshot); }
  void initialise(const FilterState& state, const Eigen::MatrixXd& covariance) override;
  StepResult predict(double dt_s, StepForm form) override;
  PredictedMeasurements predict_measurements(const std::vector<MeasurementTarget>& targets) override;
  StepResult update(const std::vector<size_t>& chosen, const Eigen::VectorXd& z, StepForm form) override;
  FeatureStatus add_inverse_depth_features(const std::vector<NewFeature>& features, bool central) override;
  FeatureStatus delete_features(const std::vector<long>& ids) override;
  FeatureStatus convert_to_xyz(long id, bool central) override;

 private:
  struct SparseRow {  // one target: d h / d[r, δφ] and d h / d entry
    Eigen::Vector2d h;
    Eigen::Matrix<double, 2, 6> J_pose, J_entry;
    Eigen::Index entry_offset = -1;  // -1: a known point, no map columns
    Eigen::Index entry_size = 0;
  };
  // P Hᵀ for the chosen rows into pht_'s first 2·|chosen| columns, using the sparsity of H and
  // reading P's column blocks straight from its lower triangle: O(N·M·(6 + entry)), no copy.
  void covariance_times_jacobian(const std::vector<size_t>& chosen);
  // One target's 2×2 H P Hᵀ from the camera pose and feature blocks of P alone (≤ 12 × 12).
  Eigen::Matrix2d innovation_block(const SparseRow& row) const;

  Eigen::MatrixXd P_;  // only the lower triangle is kept up to date
  Eigen::MatrixXd pht_;  // workspace: P Hᵀ, grown to the largest update seen, never shrunk
  std::vector<SparseRow> rows_;
  std::vector<bool> predictable_;
};

}  // namespace srslam
