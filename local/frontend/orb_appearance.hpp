#pragma once
// Appearance of the features for loop detection between submaps: a binary
// ORB descriptor (rotated BRIEF, 256 bits) at each feature's pixel in the image where the
// feature started. The descriptor is cut once, at initialisation, beside the feature's patch
// template, and travels with the submap record (Submap::appearance) to the global layer.
//
// Why upright (no orientation from the intensity centroid): a hand-held or rendered video
// revisits a place with nearly the same roll, and steering the test pattern by a noisy
// orientation estimate costs more distinctiveness than the rotation invariance buys here.
// Why one pyramid level: the feature is described at the scale it was detected at; a
// revisit from another distance is for the LSH index's distance tolerance, not the describer.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <vector>

#include "common/appearance_index.hpp"

namespace srslam {

// The same 256 bits the appearance index stores.
constexpr int kOrbDescriptorBytes = kAppearanceDescriptorBytes;
using OrbDescriptor = BinaryDescriptor;

struct OrbAppearanceOptions {
  int patch_size_px = 31;  // the side of the square the BRIEF tests are drawn in (ORB's default)
  // A pixel closer than this to the image edge gets no descriptor. ORB pads its image by
  // reflection beyond the pattern's reach, so this only limits how much of the patch may be
  // reflected border; it is smaller than ORB's default 31 so features near the edge keep one.
  int edge_threshold_px = 16;
};

struct DescribedPixel {
  bool valid = false;  // false: too close to the edge to describe
  OrbDescriptor descriptor{};
};

class OrbDescriber {
 public:
  explicit OrbDescriber(const OrbAppearanceOptions& options = {});

  // One entry per pixel, in order (8-bit grey image). A pixel ORB refuses is invalid, never
  // an exception.
  std::vector<DescribedPixel> describe(const cv::Mat& gray, const std::vector<Eigen::Vector2d>& pixels) const;

 private:
  OrbAppearanceOptions options_;
  cv::Ptr<cv::ORB> orb_;
};

}  // namespace srslam
