// The offline bundle adjustment (global/refine/bundle_adjustment.hpp) against a scene whose
// truth is known: cameras along an arc looking at a wall of points, pixels with Gaussian noise,
// a start perturbed by centimetres. The oracles are the truth and the noise: after the solve the
// reprojection RMS is the noise's (not more), and the poses and points are closer to the truth
// than the start by a wide margin. The keyframe rule and the per-frame localisation are checked
// on the same scene.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "global/refine/bundle_adjustment.hpp"
#include "global/refine/keyframe_selection.hpp"

namespace srslam {
namespace {

CameraIntrinsics test_camera() {
  CameraIntrinsics c;
  c.fx = 400;
  c.fy = 410;
  c.cx = 319.5;
  c.cy = 239.5;
  c.k1 = -0.1;
  c.k2 = 0.02;
  c.width = 640;
  c.height = 480;
  return c;
}

struct Scene {
  std::vector<SE3> cameras;  // truth, camera → world
  std::vector<Eigen::Vector3d> points;
  BundleProblem problem;     // pixels with noise, start perturbed
};

// `wide`: a longer arc with a vertical sweep and a deeper scene, which makes the intrinsics
// observable.
Scene make_scene(double pixel_sigma, std::uint64_t seed, bool wide = false) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> unit;
  Scene s;
  for (int k = 0; k < 12; ++k) {
    const double a = wide ? -0.6 + 0.1 * k : -0.3 + 0.05 * k;  // an arc 4 m from the wall's centre, looking at it
    const double b = wide ? 0.3 * std::sin(1.3 * k) : 0.0;     // and up and down
    const Eigen::Vector3d c(4.0 * std::sin(a), 0.1 * std::sin(3.0 * a) - 4.0 * std::sin(b), -4.0 * std::cos(a) + 4.0);
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(-a, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(b, Eigen::Vector3d::UnitX())).toRotationMatrix();
    s.cameras.emplace_back(SO3(R), c);
  }
  std::uniform_real_distribution<double> lateral(-2.0, 2.0), depth(wide ? -2.0 : -0.5, wide ? 2.0 : 0.5);
  for (int i = 0; i < 120; ++i) s.points.emplace_back(lateral(rng), lateral(rng), 4.0 + depth(rng));
  BundleProblem& p = s.problem;
  p.intrinsics = test_camera();
  for (std::size_t k = 0; k < s.cameras.size(); ++k) {
    for (std::size_t i = 0; i < s.points.size(); ++i) {
      const Eigen::Vector3d Xc = s.cameras[k].inverse() * s.points[i];
      const double pin[4] = {p.intrinsics.fx, p.intrinsics.fy, p.intrinsics.cx, p.intrinsics.cy};
      const double dist[5] = {p.intrinsics.k1, p.intrinsics.k2, 0, 0, 0};
      double uv[2];
      project_pinhole_radtan(pin, dist, Xc.data(), uv);
      if (uv[0] < 0 || uv[0] > 639 || uv[1] < 0 || uv[1] > 479) continue;
      p.observations.push_back({k, i, Eigen::Vector2d(uv[0] + pixel_sigma * unit(rng), uv[1] + pixel_sigma * unit(rng))});
    }
  }
  // The first camera and the farthest one's distance from it define the gauge: keep them true.
  p.T_W_C = s.cameras;
  for (std::size_t k = 1; k + 1 < p.T_W_C.size(); ++k)
    p.T_W_C[k] = SE3(SO3::exp(0.01 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng))) * s.cameras[k].rotation(),
                     s.cameras[k].translation() + 0.05 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng)));
  p.points = s.points;
  for (Eigen::Vector3d& X : p.points) X += 0.05 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
  return s;
}

double position_rms(const std::vector<SE3>& a, const std::vector<SE3>& b) {
  double sum = 0;
  for (std::size_t k = 0; k < a.size(); ++k) sum += (a[k].translation() - b[k].translation()).squaredNorm();
  return std::sqrt(sum / static_cast<double>(a.size()));
}
double point_rms(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  double sum = 0;
  for (std::size_t i = 0; i < a.size(); ++i) sum += (a[i] - b[i]).squaredNorm();
  return std::sqrt(sum / static_cast<double>(a.size()));
}

TEST(BundleAdjustment, ReachesTheNoiseAndTheTruth) {
  const double sigma = 0.5;
  Scene s = make_scene(sigma, 3);
  const double poses_before = position_rms(s.problem.T_W_C, s.cameras);
  const double points_before = point_rms(s.problem.points, s.points);
  BundleOptions o;
  o.pixel_sigma_px = sigma;
  int iterations_seen = 0;
  o.on_iteration = [&](int, double) { ++iterations_seen; };
  const BundleReport r = bundle_adjust(&s.problem, o);
  ASSERT_TRUE(r.usable) << r.message;
  const double poses_after = position_rms(s.problem.T_W_C, s.cameras);
  const double points_after = point_rms(s.problem.points, s.points);
  std::printf("  %zu observations: RMS %.2f → %.3f px (noise %.3f px per image); cameras %.4f → %.4f m, "
              "points %.4f → %.4f m, %d iterations\n",
              s.problem.observations.size(), r.rms_before_px, r.rms_after_px, sigma * std::sqrt(2.0), poses_before,
              poses_after, points_before, points_after, r.iterations);
  // The 2D error of a pixel with σ per axis has RMS σ·√2; the fit absorbs a little of it.
  EXPECT_LT(r.rms_after_px, 1.05 * sigma * std::sqrt(2.0));
  EXPECT_GT(r.rms_after_px, 0.8 * sigma * std::sqrt(2.0));
  EXPECT_LT(poses_after, 0.2 * poses_before);
  EXPECT_LT(points_after, 0.3 * points_before);
  EXPECT_GT(iterations_seen, 0);
  EXPECT_EQ(r.gauge_camera, 0u);
  EXPECT_EQ(s.problem.T_W_C[0].translation(), s.cameras[0].translation());  // held
}

// fx 2 % and cy 3 px off, on a scene deep and wide enough to tell them from the poses: refined,
// both come back and the fit reaches the noise; held, the fit stays worse.
TEST(BundleAdjustment, RefinedIntrinsicsComeBackFromAWrongStart) {
  Scene s = make_scene(0.3, 4, true);
  s.problem.intrinsics.fx *= 1.02;
  s.problem.intrinsics.cy += 3.0;
  BundleProblem held = s.problem;
  BundleOptions o;
  o.pixel_sigma_px = 0.3;
  const BundleReport r_held = bundle_adjust(&held, o);
  o.refine_intrinsics = true;
  const BundleReport r = bundle_adjust(&s.problem, o);
  ASSERT_TRUE(r.usable && r_held.usable) << r.message;
  std::printf("  held: RMS %.3f px; refined: fx %.2f (true 400, start 408), cy %.2f (true 239.5, start 242.5), "
              "RMS %.3f px\n",
              r_held.rms_after_px, s.problem.intrinsics.fx, s.problem.intrinsics.cy, r.rms_after_px);
  EXPECT_NEAR(s.problem.intrinsics.fx, 400.0, 1.0);
  EXPECT_NEAR(s.problem.intrinsics.cy, 239.5, 0.5);
  EXPECT_LT(r.rms_after_px, 1.05 * 0.3 * std::sqrt(2.0));
  EXPECT_GT(r_held.rms_after_px, r.rms_after_px);
  EXPECT_EQ(s.problem.intrinsics.p1, 0.0);  // held
}

// A camera gliding at constant velocity past a wall, pixels with 2 px of noise: the
// constant-velocity prior (the filter's model) brings the cameras closer to the truth than the
// pixels alone, and leaves the reprojection RMS at the noise.
TEST(BundleAdjustment, MotionPriorHelpsAConstantVelocityCamera) {
  std::mt19937_64 rng(12);
  std::normal_distribution<double> unit;
  std::uniform_real_distribution<double> lateral(-2.0, 2.0), depth(3.5, 4.5);
  BundleProblem p;
  p.intrinsics = test_camera();
  std::vector<SE3> truth;
  for (int k = 0; k < 15; ++k) {
    truth.emplace_back(SO3(), Eigen::Vector3d(0.1 * k, 0.0, 0.0));
    p.timestamps_s.push_back(0.1 * k);
  }
  p.motion_chains = {{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14}};
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 60; ++i) points.emplace_back(lateral(rng) + 0.7, lateral(rng), depth(rng));
  const double pin[4] = {p.intrinsics.fx, p.intrinsics.fy, p.intrinsics.cx, p.intrinsics.cy};
  const double dist[5] = {p.intrinsics.k1, p.intrinsics.k2, 0, 0, 0};
  for (std::size_t k = 0; k < truth.size(); ++k)
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d Xc = truth[k].inverse() * points[i];
      double uv[2];
      project_pinhole_radtan(pin, dist, Xc.data(), uv);
      p.observations.push_back({k, i, Eigen::Vector2d(uv[0] + 2.0 * unit(rng), uv[1] + 2.0 * unit(rng))});
    }
  p.T_W_C = truth;
  for (std::size_t k = 1; k + 1 < truth.size(); ++k)
    p.T_W_C[k] = SE3(truth[k].rotation(), truth[k].translation() + 0.03 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng)));
  p.points = points;
  BundleProblem with_prior = p;
  BundleOptions o;
  o.pixel_sigma_px = 2.0;
  const BundleReport alone = bundle_adjust(&p, o);
  o.motion_sigma_acc = 0.5;
  const BundleReport prior = bundle_adjust(&with_prior, o);
  ASSERT_TRUE(alone.usable && prior.usable);
  const double e_alone = position_rms(p.T_W_C, truth), e_prior = position_rms(with_prior.T_W_C, truth);
  std::printf("  cameras %.4f m from the pixels alone, %.4f m with the motion prior; RMS %.2f / %.2f px\n", e_alone,
              e_prior, alone.rms_after_px, prior.rms_after_px);
  EXPECT_LT(e_prior, 0.7 * e_alone);
  EXPECT_LT(prior.rms_after_px, 1.1 * 2.0 * std::sqrt(2.0));
}

TEST(BundleAdjustment, BadInputIsAStatus) {
  Scene s = make_scene(0.5, 5);
  BundleProblem one = s.problem;
  one.T_W_C.resize(1);
  EXPECT_FALSE(bundle_adjust(&one, {}).usable);
  BundleProblem bad = s.problem;
  bad.observations[0].point = bad.points.size();
  const BundleReport r = bundle_adjust(&bad, {});
  EXPECT_FALSE(r.usable);
  EXPECT_NE(r.message.find("names no"), std::string::npos) << r.message;
}

TEST(FrameLocalisation, RecoversAPerturbedPoseFromExactPixels) {
  const Scene s = make_scene(0.0, 6);
  const SE3& truth = s.cameras[5];
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  for (const BundleObservation& o : s.problem.observations)
    if (o.camera == 5) {
      points.push_back(s.points[o.point]);
      pixels.push_back(o.pixel);
    }
  SE3 T(SO3::exp(Eigen::Vector3d(0.02, -0.01, 0.015)) * truth.rotation(), truth.translation() + Eigen::Vector3d(0.1, -0.05, 0.08));
  ASSERT_TRUE(localise_frame(test_camera(), points, pixels, {}, &T));
  EXPECT_LT((T.translation() - truth.translation()).norm(), 1e-6);
  SE3 few = truth;
  points.resize(3);
  pixels.resize(3);
  EXPECT_FALSE(localise_frame(test_camera(), points, pixels, {}, &few));
}

TEST(KeyframeSelection, ParallaxAndTimeDecide) {
  Submap s;
  // 30 frames of 10 features drifting 1 px per frame: parallax 12 px every 12 frames.
  for (int f = 0; f < 30; ++f) {
    std::vector<SubmapObservation> frame;
    for (long id = 0; id < 10; ++id) frame.push_back({id, Eigen::Vector2d(100.0 + f + 10 * id, 200.0)});
    s.frame_observations.push_back(frame);
  }
  KeyframeOptions o;
  o.min_parallax_px = 12.0;
  o.max_frames_between = 100;
  EXPECT_EQ(select_keyframes(s, o), (std::vector<std::size_t>{0, 12, 24, 29}));
  o.max_frames_between = 5;
  EXPECT_EQ(select_keyframes(s, o), (std::vector<std::size_t>{0, 5, 10, 15, 20, 25, 29}));
  // A frame that sees too little is skipped; one that shares too little with the last keyframe
  // is taken.
  s.frame_observations[3].resize(2);
  for (SubmapObservation& ob : s.frame_observations[7]) ob.id += 100;
  o.max_frames_between = 100;
  EXPECT_EQ(select_keyframes(s, o), (std::vector<std::size_t>{0, 7, 8, 20, 29}));
}

}  // namespace
}  // namespace srslam
