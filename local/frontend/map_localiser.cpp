#include "local/frontend/map_localiser.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace srslam {

namespace {

// Corners everywhere, many per cell and close together: a landmark is only found where a
// corner is, and the map's features may be anywhere in the view.
MapLocaliserOptions with_whole_image_detection(MapLocaliserOptions o) {
  if (o.detection.grid_cols * o.detection.grid_rows * o.detection.max_per_cell < 200) {
    o.detection.grid_cols = 8;
    o.detection.grid_rows = 6;
    o.detection.max_per_cell = 30;
    o.detection.min_distance_px = 5.0;
  }
  return o;
}

}  // namespace

MapLocaliser::MapLocaliser(const PinholeRadTanCamera& camera, std::vector<MapLandmark> landmarks,
                           const MapLocaliserOptions& options)
    : camera_(camera),
      landmarks_(std::move(landmarks)),
      options_(with_whole_image_detection(options)),
      describer_(options_.appearance) {}

std::vector<MapLocaliser::Match> MapLocaliser::match_all(const std::vector<DescribedPixel>& described,
                                                         const std::vector<Eigen::Vector2d>& pixels) const {
  // Per landmark, the best corner (so a landmark is used once), kept when the corner's best and
  // second-best landmarks are far enough apart.
  std::vector<int> best_distance(landmarks_.size(), std::numeric_limits<int>::max());
  std::vector<long> best_corner(landmarks_.size(), -1);
  for (size_t c = 0; c < described.size(); ++c) {
    if (!described[c].valid) continue;
    int d1 = std::numeric_limits<int>::max(), d2 = d1;
    size_t l1 = 0;
    for (size_t l = 0; l < landmarks_.size(); ++l) {
      const int d = hamming_distance(described[c].descriptor, landmarks_[l].descriptor);
      if (d < d1) {
        d2 = d1;
        d1 = d;
        l1 = l;
      } else if (d < d2) {
        d2 = d;
      }
    }
    if (d1 > options_.max_hamming_bits || !(d1 < options_.ratio * d2)) continue;
    if (d1 < best_distance[l1]) {
      best_distance[l1] = d1;
      best_corner[l1] = static_cast<long>(c);
    }
  }
  std::vector<Match> out;
  for (size_t l = 0; l < landmarks_.size(); ++l)
    if (best_corner[l] >= 0) out.push_back({l, pixels[static_cast<size_t>(best_corner[l])]});
  return out;
}

std::vector<MapLocaliser::Match> MapLocaliser::match_guided(const std::vector<Eigen::Vector2d>& pixels,
                                                            const std::vector<DescribedPixel>& described,
                                                            const SE3& T_W_C, double radius_px) const {
  const SE3 T_C_W = T_W_C.inverse();
  const double r2 = radius_px * radius_px;
  std::vector<Match> out;
  for (size_t l = 0; l < landmarks_.size(); ++l) {
    Eigen::Vector2d uv;
    if (!camera_.project_fast(T_C_W * landmarks_[l].position_world, &uv) || !camera_.is_in_image(uv)) continue;
    int d1 = std::numeric_limits<int>::max(), d2 = d1;
    long c1 = -1;
    for (size_t c = 0; c < described.size(); ++c) {
      if (!described[c].valid || (pixels[c] - uv).squaredNorm() > r2) continue;
      const int d = hamming_distance(described[c].descriptor, landmarks_[l].descriptor);
      if (d < d1) {
        d2 = d1;
        d1 = d;
        c1 = static_cast<long>(c);
      } else if (d < d2) {
        d2 = d;
      }
    }
    if (c1 >= 0 && d1 <= options_.max_hamming_bits && (d2 == std::numeric_limits<int>::max() || d1 < options_.ratio * d2))
      out.push_back({l, pixels[static_cast<size_t>(c1)]});
  }
  return out;
}

std::optional<SE3> MapLocaliser::solve(const std::vector<Match>& matches, int min_inliers, int* inliers,
                                       double* depth) const {
  *inliers = 0;
  if (static_cast<int>(matches.size()) < min_inliers) return std::nullopt;
  std::vector<cv::Point3d> world;
  std::vector<cv::Point2d> normalised;
  for (const Match& m : matches) {
    const UndistortResult u = camera_.unproject(m.pixel);
    if (!u.ok()) continue;
    const Eigen::Vector3d& X = landmarks_[m.landmark].position_world;
    world.emplace_back(X.x(), X.y(), X.z());
    normalised.emplace_back(u.normalized.x(), u.normalized.y());
  }
  if (static_cast<int>(world.size()) < min_inliers) return std::nullopt;
  // In the undistorted normalised plane, so the lens model is ours; the pixel threshold
  // becomes a normalised one through the focal length.
  const cv::Matx33d K = cv::Matx33d::eye();
  const double threshold = options_.ransac_threshold_px / camera_.intrinsics().fx;
  cv::Mat rvec, tvec;
  std::vector<int> kept;
  try {
    if (!cv::solvePnPRansac(world, normalised, K, cv::noArray(), rvec, tvec, false, options_.ransac_iterations,
                            static_cast<float>(threshold), 0.999, kept, cv::SOLVEPNP_AP3P))
      return std::nullopt;
    if (static_cast<int>(kept.size()) < min_inliers) return std::nullopt;
    std::vector<cv::Point3d> w;
    std::vector<cv::Point2d> n;
    for (const int i : kept) {
      w.push_back(world[static_cast<size_t>(i)]);
      n.push_back(normalised[static_cast<size_t>(i)]);
    }
    cv::solvePnPRefineLM(w, n, K, cv::noArray(), rvec, tvec);
  } catch (const cv::Exception&) {
    return std::nullopt;  // a degenerate sample set: the frame is not localised
  }
  cv::Mat Rcv;
  cv::Rodrigues(rvec, Rcv);
  Eigen::Matrix3d R_C_W;
  Eigen::Vector3d t_C_W;
  cv::cv2eigen(Rcv, R_C_W);
  cv::cv2eigen(tvec, t_C_W);
  if (!R_C_W.allFinite() || !t_C_W.allFinite()) return std::nullopt;
  // In the normalised plane a point behind the camera projects where its mirror image in
  // front does, so a pose that puts the landmarks behind it can fit them perfectly: the
  // inliers must be in front.
  std::vector<double> depths;
  for (const int i : kept) {
    const cv::Point3d& X = world[static_cast<size_t>(i)];
    const double z = R_C_W.row(2).dot(Eigen::Vector3d(X.x, X.y, X.z)) + t_C_W.z();
    if (!(z > 0)) return std::nullopt;  // the refinement used it: the whole pose is suspect
    depths.push_back(z);
  }
  *inliers = static_cast<int>(depths.size());
  std::nth_element(depths.begin(), depths.begin() + static_cast<long>(depths.size() / 2), depths.end());
  *depth = depths[depths.size() / 2];
  return SE3(SO3::nearest(R_C_W), t_C_W).inverse();
}

bool MapLocaliser::near_prediction(const SE3& pose, const SE3& predicted, double depth) const {
  const SE3 d = predicted.inverse() * pose;
  const double steps = 1 + frames_since_last_;
  const double angle_deg = d.rotation().log().norm() * 180.0 / M_PI;
  return angle_deg <= options_.max_rotation_step_deg * steps &&
         d.translation().norm() <= options_.max_translation_step_of_depth * depth * steps;
}

Localisation MapLocaliser::localise(const cv::Mat& gray) {
  Localisation out;
  const std::vector<DetectedCorner> corners = detect_in_empty_cells(gray, {}, options_.detection);
  std::vector<Eigen::Vector2d> pixels;
  pixels.reserve(corners.size());
  for (const DetectedCorner& c : corners) pixels.push_back(c.pixel);
  const std::vector<DescribedPixel> described = describer_.describe(gray, pixels);
  for (const DescribedPixel& d : described) out.corners += d.valid;
  std::optional<SE3> pose;
  const bool recent = last_ && frames_since_last_ <= options_.max_frames_guided_blind;
  SE3 predicted;
  if (recent) {
    // The last pose: a velocity from two poses of a handful of landmarks each is mostly their
    // noise, which extrapolating would only carry further.
    predicted = *last_;
    const double radius = options_.guided_radius_px * (1 + frames_since_last_);
    const std::vector<Match> guided = match_guided(pixels, described, predicted, radius);
    double depth = 0;
    pose = solve(guided, options_.min_inliers_guided, &out.inliers, &depth);
    const bool near = pose && near_prediction(*pose, predicted, depth);
    if (pose && !near) pose.reset();
    out.matches = static_cast<int>(guided.size());
    out.guided = pose.has_value();
  }
  if (!pose) {
    const std::vector<Match> all = match_all(described, pixels);
    double depth = 0;
    pose = solve(all, options_.min_inliers, &out.inliers, &depth);
    if (pose && recent && !near_prediction(*pose, predicted, depth)) pose.reset();
    out.matches = static_cast<int>(all.size());
  }
  if (pose) {
    last_ = pose;
    frames_since_last_ = 0;
  } else {
    ++frames_since_last_;
  }
  if (pose) {
    out.localised = true;
    out.T_W_C = *pose;
  }
  return out;
}

}  // namespace srslam
