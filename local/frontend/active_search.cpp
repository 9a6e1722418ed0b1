#include "local/frontend/active_search.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <vector>

namespace srslam {

namespace {

// Mean and the centred sum of squares of a patch, for NCC.
void patch_moments(const cv::Mat& p, double* mean, double* centred_norm) {
  double s = 0, ss = 0;
  for (int y = 0; y < p.rows; ++y)
    for (int x = 0; x < p.cols; ++x) {
      const double v = p.at<uint8_t>(y, x);
      s += v;
      ss += v * v;
    }
  const double n = static_cast<double>(p.rows * p.cols);
  *mean = s / n;
  *centred_norm = std::sqrt(std::max(0.0, ss - s * s / n));
}

// NCC of the template with the image window centred at (cx, cy); −1 when the window is flat.
double ncc_at(const cv::Mat& img, const cv::Mat& t, double t_mean, double t_norm, int cx, int cy) {
  const int r = t.rows / 2;
  double s = 0, ss = 0, st = 0;
  for (int y = -r; y <= r; ++y) {
    const uint8_t* row = img.ptr<uint8_t>(cy + y) + (cx - r);
    const uint8_t* trow = t.ptr<uint8_t>(y + r);
    for (int x = 0; x < t.cols; ++x) {
      const double v = row[x];
      s += v;
      ss += v * v;
      st += v * (trow[x] - t_mean);
    }
  }
  const double n = static_cast<double>(t.rows * t.cols);
  const double norm = std::sqrt(std::max(0.0, ss - s * s / n));
  if (norm < 1e-9 || t_norm < 1e-9) return -1.0;
  return st / (norm * t_norm);
}

}  // namespace

PatchTemplate cut_template(const cv::Mat& gray, const Eigen::Vector2d& pixel, const ActiveSearchOptions& o) {
  PatchTemplate t;
  const int r = o.patch_radius_px;
  if (!pixel.allFinite()) return t;
  const int cx = static_cast<int>(std::lround(pixel.x())), cy = static_cast<int>(std::lround(pixel.y()));
  if (cx - r < 0 || cy - r < 0 || cx + r >= gray.cols || cy + r >= gray.rows) return t;
  cv::Mat p = gray(cv::Rect(cx - r, cy - r, 2 * r + 1, 2 * r + 1)).clone();
  double mean = 0, norm = 0;
  patch_moments(p, &mean, &norm);
  if (norm / std::sqrt(static_cast<double>(p.total())) < o.min_template_stddev) return t;
  t.patch = p;
  return t;
}

SearchResult search_in_ellipse(const cv::Mat& gray, const PatchTemplate& tmpl, const Eigen::Vector2d& predicted,
                               const Eigen::Matrix2d& S, const ActiveSearchOptions& o) {
  SearchResult res;
  if (!tmpl.valid() || !predicted.allFinite() || !S.allFinite()) return res;
  const Eigen::LLT<Eigen::Matrix2d> llt(S);
  if (llt.info() != Eigen::Success) return res;
  const Eigen::Matrix2d S_inv = llt.solve(Eigen::Matrix2d::Identity());
  const int r = tmpl.patch.rows / 2;
  // The ellipse's bounding box: half-widths n·√S_xx and n·√S_yy, clipped.
  const double hx = std::min(o.max_search_radius_px, o.n_sigma * std::sqrt(S(0, 0)));
  const double hy = std::min(o.max_search_radius_px, o.n_sigma * std::sqrt(S(1, 1)));
  const int x0 = std::max(r, static_cast<int>(std::floor(predicted.x() - hx)));
  const int x1 = std::min(gray.cols - 1 - r, static_cast<int>(std::ceil(predicted.x() + hx)));
  const int y0 = std::max(r, static_cast<int>(std::floor(predicted.y() - hy)));
  const int y1 = std::min(gray.rows - 1 - r, static_cast<int>(std::ceil(predicted.y() + hy)));
  if (x1 < x0 || y1 < y0) return res;
  double t_mean = 0, t_norm = 0;
  patch_moments(tmpl.patch, &t_mean, &t_norm);
  const double gate = o.n_sigma * o.n_sigma;
  const int W = x1 - x0 + 1, H = y1 - y0 + 1;
  std::vector<double> score(static_cast<size_t>(W * H), -2.0);
  int best_x = -1, best_y = -1;
  double best = -2.0;
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const Eigen::Vector2d nu(x - predicted.x(), y - predicted.y());
      if (nu.dot(S_inv * nu) > gate) continue;
      const double c = ncc_at(gray, tmpl.patch, t_mean, t_norm, x, y);
      ++res.positions_tested;
      score[static_cast<size_t>((y - y0) * W + (x - x0))] = c;
      if (c > best) {
        best = c;
        best_x = x;
        best_y = y;
      }
    }
  if (best_x < 0 || best < o.min_ncc) {
    res.ncc = best;
    return res;
  }
  // Sub-pixel: a parabola through the best score and its two neighbours on each axis (when
  // they were scored; at the ellipse's rim the integer position stands).
  const auto at = [&](int x, int y) {
    if (x < x0 || x > x1 || y < y0 || y > y1) return -2.0;
    return score[static_cast<size_t>((y - y0) * W + (x - x0))];
  };
  const auto offset = [](double m, double c0, double p) {
    const double den = m - 2 * c0 + p;
    if (m < -1.5 || p < -1.5 || den >= 0) return 0.0;
    return std::clamp(0.5 * (m - p) / den, -0.5, 0.5);
  };
  res.found = true;
  res.ncc = best;
  res.pixel = Eigen::Vector2d(best_x + offset(at(best_x - 1, best_y), best, at(best_x + 1, best_y)),
                              best_y + offset(at(best_x, best_y - 1), best, at(best_x, best_y + 1)));
  return res;
}

}  // namespace srslam
