#pragma once
// Active search (Davison's MonoSLAM): a feature is looked for only inside the ellipse its
// predicted measurement and 2×2 innovation covariance define, by normalised cross-correlation
// of the patch stored when the feature was initialised. The ellipse is what makes matching
// cheap and what keeps repeated texture from being matched far from where the filter says the
// feature must be.
#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace srslam {

struct ActiveSearchOptions {
  int patch_radius_px = 5;           // an 11 × 11 template
  double n_sigma = 3.0;              // the ellipse: νᵀ S⁻¹ ν ≤ n_sigma²
  double max_search_radius_px = 40;  // a huge ellipse (a lost feature) is clipped, not scanned whole
  double min_ncc = 0.8;              // below this the best candidate is not a match
  double min_template_stddev = 4.0;  // grey levels: a flat patch cannot be matched
};

// A patch cut from the image where a feature started (8-bit grey, (2r+1)²).
struct PatchTemplate {
  cv::Mat patch;  // CV_8UC1
  bool valid() const { return !patch.empty(); }
};

// The patch centred on the (rounded) pixel; empty when it does not fit in the image or is
// too flat to match.
PatchTemplate cut_template(const cv::Mat& gray, const Eigen::Vector2d& pixel, const ActiveSearchOptions& options);

struct SearchResult {
  bool found = false;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // sub-pixel, OpenCV convention
  double ncc = 0.0;
  long positions_tested = 0;
};

// One search as it happened, for the annotated video (srslam run --viz): the ellipse scanned is
// the n_sigma region of innovation_covariance_px2 around predicted_px.
struct SearchTrace {
  long id = 0;
  Eigen::Vector2d predicted_px = Eigen::Vector2d::Zero();
  Eigen::Matrix2d innovation_covariance_px2 = Eigen::Matrix2d::Identity();
  bool found = false;
  Eigen::Vector2d matched_px = Eigen::Vector2d::Zero();  // valid when found
};

// Scans every integer position inside the ellipse around `predicted` (clipped to the image and
// to max_search_radius_px), returns the best NCC position refined to sub-pixel by fitting a
// parabola through its neighbours in x and in y.
SearchResult search_in_ellipse(const cv::Mat& gray, const PatchTemplate& tmpl, const Eigen::Vector2d& predicted,
                               const Eigen::Matrix2d& innovation_covariance, const ActiveSearchOptions& options);

}  // namespace srslam
