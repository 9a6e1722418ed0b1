// Detection in the empty cells only: no corner in a cell that already holds a feature, none
// in a flat cell, none at the border or beside an existing feature, and every other textured
// cell offers its best corner first.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <set>

#include "local/frontend/feature_detection.hpp"

namespace srslam {
namespace {

// Blurred noise (corners everywhere) with the bottom-right cell nearly flat.
cv::Mat scene(const FeatureDetectionOptions& o) {
  cv::Mat noise(480, 640, CV_8UC1);
  cv::RNG rng(21);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat img;
  cv::GaussianBlur(noise, img, cv::Size(0, 0), 2.0);
  cv::normalize(img, img, 0, 255, cv::NORM_MINMAX);
  const int cw = 640 / o.grid_cols, ch = 480 / o.grid_rows;
  // Faint (±3 grey levels, like compression noise on a plain wall), with a margin so that no
  // gradient window of the cell reaches the texture: its relative corner quality is as good
  // as anywhere, only the absolute floor refuses it.
  cv::Mat faint(ch + 20, cw + 20, CV_8UC1);
  rng.fill(faint, cv::RNG::UNIFORM, 97, 104);
  cv::GaussianBlur(faint, faint, cv::Size(0, 0), 1.0);
  faint.copyTo(img(cv::Rect(640 - cw - 20, 480 - ch - 20, cw + 20, ch + 20)));
  return img;
}

void check(const FeatureDetectionOptions& o) {
  const cv::Mat img = scene(o);
  // Features already in cells 0, 1 and 5 (of 4 × 3); one sits 5 px from the border of cell 6.
  const std::vector<Eigen::Vector2d> existing = {{60, 60}, {200, 100}, {250, 200}, {315, 200}};
  const std::set<int> occupied = {0, 1, 5};
  const int flat_cell = o.grid_cols * o.grid_rows - 1;
  const std::vector<DetectedCorner> c = detect_in_empty_cells(img, existing, o);
  ASSERT_FALSE(c.empty());
  std::set<int> cells_seen;
  for (const DetectedCorner& d : c) {
    EXPECT_EQ(d.cell, grid_cell_of(d.pixel, 640, 480, o.grid_cols, o.grid_rows));
    EXPECT_FALSE(occupied.count(d.cell)) << d.pixel.transpose();
    EXPECT_NE(d.cell, flat_cell) << d.pixel.transpose();
    EXPECT_GE(d.pixel.x(), o.border_px);
    EXPECT_GE(d.pixel.y(), o.border_px);
    EXPECT_LE(d.pixel.x(), 639 - o.border_px);
    EXPECT_LE(d.pixel.y(), 479 - o.border_px);
    for (const Eigen::Vector2d& e : existing) EXPECT_GE((d.pixel - e).norm(), o.occupied_radius_px);
    cells_seen.insert(d.cell);
  }
  // Cells 6 and 4 are empty even though a feature sits close to their edge.
  const std::set<int> expected = {2, 3, 4, 6, 7, 8, 9, 10};
  EXPECT_EQ(cells_seen, expected);
  // Round-robin: the first entries are one per cell.
  std::set<int> first;
  for (size_t k = 0; k < expected.size(); ++k) first.insert(c[k].cell);
  EXPECT_EQ(first.size(), expected.size());
  EXPECT_LE(c.size(), expected.size() * static_cast<size_t>(o.max_per_cell));
}

TEST(FeatureDetection, ShiTomasiOnlyInEmptyTexturedCells) { check(FeatureDetectionOptions()); }

TEST(FeatureDetection, FastOnlyInEmptyTexturedCells) {
  FeatureDetectionOptions o;
  o.detector = CornerDetector::fast;
  o.fast_threshold = 10;
  check(o);
}

TEST(FeatureDetection, NothingWhenEveryCellIsTakenOrTheImageIsBad) {
  const FeatureDetectionOptions o;
  const cv::Mat img = scene(o);
  std::vector<Eigen::Vector2d> everywhere;
  for (int cy = 0; cy < o.grid_rows; ++cy)
    for (int cx = 0; cx < o.grid_cols; ++cx) everywhere.push_back({(cx + 0.5) * 640 / o.grid_cols, (cy + 0.5) * 480 / o.grid_rows});
  EXPECT_TRUE(detect_in_empty_cells(img, everywhere, o).empty());
  EXPECT_TRUE(detect_in_empty_cells(cv::Mat(), {}, o).empty());
  EXPECT_TRUE(detect_in_empty_cells(cv::Mat(480, 640, CV_32FC1, cv::Scalar(0)), {}, o).empty());
}

}  // namespace
}  // namespace srslam
