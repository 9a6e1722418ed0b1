#pragma once
// The on-disk synthetic dataset, in memory. The folder form is a contract (docs/architecture.md,
// "Dataset of observations"): other tools write it too, so readers validate everything.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "common/camera.hpp"
#include "common/trajectory_io.hpp"

namespace srslam {

struct Landmark {
  long id = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

// One measured pixel, as the (possibly distorted) camera sees it.
struct Observation {
  long frame = 0;
  long landmark_id = 0;
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
};

struct Dataset {
  CameraIntrinsics calibration;
  Trajectory groundtruth;                 // frame i is groundtruth[i]
  std::vector<Observation> observations;  // sorted by frame
  std::vector<Landmark> landmarks;        // truth; may be empty for foreign datasets
  std::vector<Landmark> known_points;     // reference points treated as constants; optional

  // Index range [begin, end) of frame f's observations in `observations`.
  std::pair<size_t, size_t> observations_of_frame(long f) const;
};

// Reads DIR/{calib.yaml, groundtruth.txt, observations.txt, landmarks.txt?, known_points.txt?}.
// Throws InputError naming the file and line of the first problem.
Dataset read_dataset(const std::string& dir);

// Writes every file atomically; creates DIR.
void write_dataset(const std::string& dir, const Dataset& dataset);

}  // namespace srslam
