#include "local/frontend/orb_appearance.hpp"

#include <algorithm>
#include <cstring>

namespace srslam {

OrbDescriber::OrbDescriber(const OrbAppearanceOptions& options) : options_(options) {
  const int patch = std::max(5, options_.patch_size_px);
  const int edge = std::max(1, options_.edge_threshold_px);
  // nfeatures and the FAST threshold only matter for detection, which is never asked for.
  orb_ = cv::ORB::create(500, 1.2f, 1, edge, 0, 2, cv::ORB::HARRIS_SCORE, patch, 20);
}

std::vector<DescribedPixel> OrbDescriber::describe(const cv::Mat& gray, const std::vector<Eigen::Vector2d>& pixels) const {
  std::vector<DescribedPixel> out(pixels.size());
  if (pixels.empty() || gray.empty() || gray.type() != CV_8UC1) return out;
  std::vector<cv::KeyPoint> keypoints;
  keypoints.reserve(pixels.size());
  for (size_t k = 0; k < pixels.size(); ++k) {
    if (!pixels[k].allFinite()) continue;
    // angle 0: upright (see the header); class_id finds the pixel again after ORB drops some.
    keypoints.emplace_back(cv::Point2f(static_cast<float>(pixels[k].x()), static_cast<float>(pixels[k].y())),
                           static_cast<float>(options_.patch_size_px), 0.0f, 0.0f, 0, static_cast<int>(k));
  }
  if (keypoints.empty()) return out;
  cv::Mat descriptors;
  try {
    orb_->compute(gray, keypoints, descriptors);
  } catch (const cv::Exception&) {
    return out;  // every pixel stays undescribed; the feature is then only tracked, not recognised
  }
  if (descriptors.type() != CV_8UC1 || descriptors.cols != kOrbDescriptorBytes ||
      descriptors.rows != static_cast<int>(keypoints.size()))
    return out;
  for (int r = 0; r < descriptors.rows; ++r) {
    const int k = keypoints[static_cast<size_t>(r)].class_id;
    if (k < 0 || k >= static_cast<int>(out.size())) continue;
    out[static_cast<size_t>(k)].valid = true;
    std::memcpy(out[static_cast<size_t>(k)].descriptor.data(), descriptors.ptr<std::uint8_t>(r), kOrbDescriptorBytes);
  }
  return out;
}

}  // namespace srslam
