#include "local/frontend/feature_detection.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace srslam {

int grid_cell_of(const Eigen::Vector2d& px, int width, int height, int cols, int rows) {
  const int cx = std::clamp(static_cast<int>(px.x() * cols / width), 0, cols - 1);
  const int cy = std::clamp(static_cast<int>(px.y() * rows / height), 0, rows - 1);
  return cy * cols + cx;
}

namespace {

// The corners of one region, strongest first, at least min_distance apart.
std::vector<cv::Point2f> corners_in(const cv::Mat& roi, const FeatureDetectionOptions& o, int wanted) {
  std::vector<cv::Point2f> out;
  if (roi.cols < o.block_size_px || roi.rows < o.block_size_px) return out;
  if (o.detector == CornerDetector::shi_tomasi) {
    cv::goodFeaturesToTrack(roi, out, wanted, o.quality_level, o.min_distance_px, cv::noArray(), o.block_size_px,
                            false);
    return out;
  }
  std::vector<cv::KeyPoint> kp;
  cv::FAST(roi, kp, o.fast_threshold, true);
  std::stable_sort(kp.begin(), kp.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
  for (const cv::KeyPoint& k : kp) {
    if (static_cast<int>(out.size()) >= wanted) break;
    bool far = true;
    for (const cv::Point2f& q : out) far = far && cv::norm(q - k.pt) >= o.min_distance_px;
    if (far) out.push_back(k.pt);
  }
  return out;
}

// The smaller eigenvalue of the mean of [gx², gx·gy; gx·gy, gy²] over a block around (x, y),
// with central differences; 0 when the block does not fit.
double min_gradient_eigenvalue(const cv::Mat& g, int x, int y, int block) {
  const int h = block / 2;
  if (x - h - 1 < 0 || y - h - 1 < 0 || x + h + 1 >= g.cols || y + h + 1 >= g.rows) return 0.0;
  double a = 0, b = 0, c = 0;
  for (int v = y - h; v <= y + h; ++v) {
    const uint8_t* row = g.ptr<uint8_t>(v);
    const uint8_t* up = g.ptr<uint8_t>(v - 1);
    const uint8_t* down = g.ptr<uint8_t>(v + 1);
    for (int u = x - h; u <= x + h; ++u) {
      const double gx = 0.5 * (row[u + 1] - row[u - 1]), gy = 0.5 * (down[u] - up[u]);
      a += gx * gx;
      b += gx * gy;
      c += gy * gy;
    }
  }
  const double n = static_cast<double>((2 * h + 1) * (2 * h + 1));
  a /= n;
  b /= n;
  c /= n;
  return 0.5 * (a + c) - std::sqrt(0.25 * (a - c) * (a - c) + b * b);
}

}  // namespace

std::vector<DetectedCorner> detect_in_empty_cells(const cv::Mat& gray, const std::vector<Eigen::Vector2d>& existing,
                                                  const FeatureDetectionOptions& o) {
  std::vector<DetectedCorner> out;
  if (gray.empty() || gray.type() != CV_8UC1 || o.grid_cols < 1 || o.grid_rows < 1) return out;
  const int W = gray.cols, H = gray.rows, cells = o.grid_cols * o.grid_rows;
  std::vector<bool> occupied(static_cast<size_t>(cells), false);
  for (const Eigen::Vector2d& p : existing)
    if (p.allFinite() && p.x() >= 0 && p.y() >= 0 && p.x() <= W - 1 && p.y() <= H - 1)
      occupied[static_cast<size_t>(grid_cell_of(p, W, H, o.grid_cols, o.grid_rows))] = true;
  const auto near_existing = [&](const Eigen::Vector2d& q) {
    for (const Eigen::Vector2d& p : existing)
      if ((p - q).squaredNorm() < o.occupied_radius_px * o.occupied_radius_px) return true;
    return false;
  };
  std::vector<std::vector<DetectedCorner>> per_cell(static_cast<size_t>(cells));
  const int b = static_cast<int>(std::ceil(o.border_px));
  for (int cy = 0; cy < o.grid_rows; ++cy)
    for (int cx = 0; cx < o.grid_cols; ++cx) {
      const int cell = cy * o.grid_cols + cx;
      if (occupied[static_cast<size_t>(cell)]) continue;
      // The pixels whose cell is this one (the inverse of grid_cell_of), inside the border.
      const int x0 = std::max(b, (cx * W + o.grid_cols - 1) / o.grid_cols);
      const int x1 = std::min(W - b, ((cx + 1) * W + o.grid_cols - 1) / o.grid_cols);
      const int y0 = std::max(b, (cy * H + o.grid_rows - 1) / o.grid_rows);
      const int y1 = std::min(H - b, ((cy + 1) * H + o.grid_rows - 1) / o.grid_rows);
      if (x1 <= x0 || y1 <= y0) continue;
      // A few more than needed, since some fall next to an existing feature.
      for (const cv::Point2f& c : corners_in(gray(cv::Rect(x0, y0, x1 - x0, y1 - y0)), o, 2 * o.max_per_cell)) {
        const Eigen::Vector2d px(c.x + x0, c.y + y0);
        if (static_cast<int>(per_cell[static_cast<size_t>(cell)].size()) >= o.max_per_cell) break;
        if (near_existing(px)) continue;
        if (min_gradient_eigenvalue(gray, static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())),
                                    o.block_size_px) < o.min_corner_eigenvalue)
          continue;
        per_cell[static_cast<size_t>(cell)].push_back({px, cell});
      }
    }
  for (int rank = 0; rank < o.max_per_cell; ++rank)
    for (const std::vector<DetectedCorner>& c : per_cell)
      if (rank < static_cast<int>(c.size())) out.push_back(c[static_cast<size_t>(rank)]);
  return out;
}

}  // namespace srslam
