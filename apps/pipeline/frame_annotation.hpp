#pragma once
// What `srslam run --viz` and the live window draw on a frame: each searched feature's
// ellipse (the n-σ region of its innovation covariance, the very region active search
// scanned), its match when one was found, and a line of text with the frame, the submap and
// the count of matches. Drawing only; the sinks are in viz_sinks.hpp.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "local/frontend/active_search.hpp"

namespace srslam {

struct FrameOverlay {
  long frame = 0;
  long submap_id = 0;
  bool tracked = false;
  double ellipse_sigmas = 3.0;  // the search's n_sigma, so the drawn ellipse is the scanned one
  std::vector<SearchTrace> searches;
};

// A colour copy of `gray` (CV_8UC1) with the overlay drawn. Ellipses whose covariance is not
// positive definite or not finite are skipped, not drawn wrong.
cv::Mat draw_frame_overlay(const cv::Mat& gray, const FrameOverlay& overlay);

}  // namespace srslam
