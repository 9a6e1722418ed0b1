#include "apps/experiments/bench_world.hpp"

#include <cmath>
#include <random>

#include "common/so3.hpp"
#include "datasets/synthetic_world.hpp"

namespace srslam {

Dataset make_bench_dataset(long points, long frames, long observed, uint64_t seed) {
  Dataset d;
  d.calibration = synthetic_camera(false);
  const PinholeRadTanCamera cam(d.calibration);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> depth(3.0, 8.0), spread(-0.45, 0.45);
  std::normal_distribution<double> pixel(0.0, 0.5);
  for (long id = 0; id < points; ++id) {
    const double z = depth(rng);
    d.landmarks.push_back({id, Eigen::Vector3d(spread(rng) * z, 0.75 * spread(rng) * z, z)});
  }
  const double fps = d.calibration.fps;
  for (long f = 0; f < frames; ++f) {
    const double t = f / fps;
    StampedPose p;
    p.timestamp_s = t;
    p.position = Eigen::Vector3d(0.1 * t, 0.02 * std::sin(t), 0.0);
    p.orientation = Eigen::Quaterniond(SO3::exp(Eigen::Vector3d(0.01 * std::sin(2 * t), 0.05 * t, 0.0)).matrix());
    d.groundtruth.push_back(p);
    const Eigen::Matrix3d R = p.orientation.toRotationMatrix();
    for (long k = 0; k < points; ++k) {
      const long id = (f * observed + k) % points;
      Eigen::Vector2d uv;
      if (!cam.project(R.transpose() * (d.landmarks[static_cast<size_t>(id)].position - p.position), &uv)) continue;
      d.observations.push_back({f, id, uv + Eigen::Vector2d(pixel(rng), pixel(rng))});
    }
  }
  return d;
}

}  // namespace srslam
