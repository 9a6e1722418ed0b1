#include "common/error.hpp"
#include "local/filter/ekf.hpp"
#include "local/filter/srukf.hpp"
#include "local/filter/srukf_dense.hpp"
#include "local/filter/ukf.hpp"

namespace srslam {

std::vector<std::string> filter_names() { return {"ekf", "ukf", "srukf_dense", "srukf"}; }

std::unique_ptr<Filter> make_filter(const std::string& name, const PinholeRadTanCamera& camera,
                                    const FilterOptions& options) {
  if (name == "ekf") return std::make_unique<EkfFilter>(camera, options);
  if (name == "ukf") return std::make_unique<UkfFilter>(camera, options);
  if (name == "srukf_dense") return std::make_unique<SrukfDenseFilter>(camera, options);
  if (name == "srukf") return std::make_unique<SrukfFilter>(camera, options);
  throw InputError("filter '" + name + "' unknown (known: ekf, ukf, srukf_dense, srukf)");
}

}  // namespace srslam
