#include "apps/pipeline/frame_annotation.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

namespace srslam {
namespace {

const cv::Scalar kMatched(60, 220, 60);   // BGR
const cv::Scalar kMissed(40, 40, 230);
const cv::Scalar kText(255, 255, 255);

cv::Point to_point(const Eigen::Vector2d& p) {
  return {static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y()))};
}

bool finite_pixel(const Eigen::Vector2d& p) {
  // cv::Point is int; a prediction far outside the image would overflow the rounding.
  return p.allFinite() && std::abs(p.x()) < 1e6 && std::abs(p.y()) < 1e6;
}

void draw_ellipse(cv::Mat& image, const SearchTrace& s, double sigmas, const cv::Scalar& colour) {
  const Eigen::Matrix2d S = 0.5 * (s.innovation_covariance_px2 + s.innovation_covariance_px2.transpose());
  if (!S.allFinite() || !finite_pixel(s.predicted_px)) return;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(S);
  if (eig.info() != Eigen::Success || eig.eigenvalues()(0) <= 0.0) return;
  // cv::ellipse takes half-axes and the angle of the first axis, in degrees.
  const double major = sigmas * std::sqrt(eig.eigenvalues()(1));
  const double minor = sigmas * std::sqrt(eig.eigenvalues()(0));
  if (major > 1e4) return;
  const Eigen::Vector2d axis = eig.eigenvectors().col(1);
  const double angle_deg = std::atan2(axis.y(), axis.x()) * 180.0 / M_PI;
  cv::ellipse(image, cv::RotatedRect(cv::Point2f(static_cast<float>(s.predicted_px.x()), static_cast<float>(s.predicted_px.y())),
                                     cv::Size2f(static_cast<float>(2 * major), static_cast<float>(2 * minor)),
                                     static_cast<float>(angle_deg)),
              colour, 1, cv::LINE_AA);
}

}  // namespace

cv::Mat draw_frame_overlay(const cv::Mat& gray, const FrameOverlay& o) {
  cv::Mat out;
  cv::cvtColor(gray, out, cv::COLOR_GRAY2BGR);
  long matched = 0;
  for (const SearchTrace& s : o.searches) {
    const cv::Scalar colour = s.found ? kMatched : kMissed;
    draw_ellipse(out, s, o.ellipse_sigmas, colour);
    if (s.found && finite_pixel(s.matched_px)) {
      cv::drawMarker(out, to_point(s.matched_px), colour, cv::MARKER_CROSS, 7, 1, cv::LINE_AA);
      ++matched;
    }
  }
  const std::string text = "frame " + std::to_string(o.frame) + "  submap " + std::to_string(o.submap_id) + "  matched " +
                           std::to_string(matched) + "/" + std::to_string(o.searches.size()) +
                           (o.tracked ? "" : "  NOT TRACKED");
  cv::putText(out, text, cv::Point(8, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(out, text, cv::Point(8, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1, cv::LINE_AA);
  return out;
}

}  // namespace srslam
