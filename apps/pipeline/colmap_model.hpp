#pragma once
// A map in COLMAP's text format (cameras.txt, images.txt, points3D.txt), so that tools that read
// COLMAP models (photogrammetry, Gaussian splatting) take srslam's keyframes and landmarks.
//
// Conventions that differ from srslam's: COLMAP puts the centre of the top-left pixel at
// (0.5, 0.5), OpenCV (and srslam) at (0, 0), so principal point and 2D points move by half a
// pixel; images.txt holds world-to-camera poses, q = (w, x, y, z); the camera is OPENCV
// (fx fy cx cy k1 k2 p1 p2), or FULL_OPENCV when k3 is not zero.
#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "common/camera.hpp"
#include "common/se3.hpp"

namespace srslam {

struct ColmapImage {
  std::string name;  // a file name under images/
  SE3 T_W_C;         // camera → world; written inverted
  // Each 2D point, as observed (srslam's pixel convention), and its 3D point's id or -1.
  std::vector<std::pair<Eigen::Vector2d, long>> points2d;
};

struct ColmapPoint {
  long id = 0;  // ≥ 1
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double error_px = 0.0;  // mean reprojection error over the track
  std::vector<std::pair<long, long>> track;  // (image id, index into that image's points2d)
};

struct ColmapModel {
  CameraIntrinsics intrinsics;
  std::vector<ColmapImage> images;  // image id = index + 1
  std::vector<ColmapPoint> points;
};

// Writes DIR/cameras.txt, images.txt and points3D.txt (each atomically); DIR must exist.
void write_colmap_text_model(const std::string& dir, const ColmapModel& model);

}  // namespace srslam
