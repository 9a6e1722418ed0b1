#pragma once
// Where new features can start: corners (Shi–Tomasi through cv::goodFeaturesToTrack, or FAST)
// found only in the image cells that hold no feature yet, so the map spreads over the view
// instead of piling up on the most textured spot (SceneLib's and Civera et al.'s policy).
//
// Each empty cell is searched through its own region of interest, which plays the part of a
// mask: OpenCV's mask argument only filters corners after the response has been computed
// over the whole image, and the occupied cells are most of the image once tracking runs.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace srslam {

enum class CornerDetector { shi_tomasi, fast };

struct FeatureDetectionOptions {
  CornerDetector detector = CornerDetector::shi_tomasi;
  int grid_cols = 4, grid_rows = 3;  // the map manager's cells, so "empty" means the same to both
  int max_per_cell = 2;              // the manager takes the best of a cell first
  double border_px = 16.0;           // a corner needs room for its stored patch
  double occupied_radius_px = 15.0;  // no corner this close to an existing feature
  // Shi–Tomasi: the smaller eigenvalue of the gradient matrix must reach this fraction of the
  // best one in the cell, and corners keep this distance from each other.
  double quality_level = 0.01;
  double min_distance_px = 10.0;
  int block_size_px = 5;
  int fast_threshold = 20;       // grey levels
  // Absolute floor: the smaller eigenvalue of the mean gradient matrix over the block, in
  // (grey levels / px)². The quality level is relative to a cell's best corner, so a cell of
  // plain floor or wall would otherwise still offer its compression noise as corners.
  double min_corner_eigenvalue = 20.0;
};

struct DetectedCorner {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // OpenCV convention
  int cell = 0;  // row-major index in the grid
};

// Cell of a pixel in a grid of cols × rows over a width × height image.
int grid_cell_of(const Eigen::Vector2d& pixel, int width, int height, int cols, int rows);

// Corners in the cells that contain none of `existing` (pixels of the features already there),
// ordered round-robin over the cells: every cell's best, then every cell's second best, …
std::vector<DetectedCorner> detect_in_empty_cells(const cv::Mat& gray, const std::vector<Eigen::Vector2d>& existing,
                                                  const FeatureDetectionOptions& options);

}  // namespace srslam
