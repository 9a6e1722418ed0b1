#pragma once
#include <memory>
// The structured square-root UKF (Holmes, Klein, Murray 2008; docs/algorithm.md §3–4):
//   predict in O(N·c²): pairing the ± deviations leaves S_mm untouched and only a QR of the
//   camera columns remains;
//   update in O(N²·M): the level-3 semiseparable downdate S' = T S, never forming U.
#include "local/filter/srukf_dense.hpp"

namespace srslam {

class SrukfFilter final : public SrukfDenseFilter {
 public:
  SrukfFilter(const PinholeRadTanCamera& camera, const FilterOptions& options)
      : SrukfDenseFilter(camera, options, "srukf") {}
  std::unique_ptr<Filter> clone() const override { return std::make_unique<SrukfFilter>(*this); }
  void restore(const Filter& snapshot) override { *this = dynamic_cast<const SrukfFilter&>(snapshot); }

 protected:
  bool predict_covariance(const PropagatedCameras& cams, const SigmaWeights& w, std::string* why) override;
  bool update_state(const MeasurementDeviations& d, const SigmaWeights& w, const Eigen::VectorXd& innovation,
                    std::string* why) override;
};

// The pairing of docs/algorithm.md §3 on its own, for tests and the benchmark: the new factor from
// the old one and the propagated cameras, with the map block copied and exact zeros below it.
bool predict_structured(Eigen::MatrixXd* S, const PropagatedCameras& cams, const SigmaWeights& w, std::string* why);

}  // namespace srslam
