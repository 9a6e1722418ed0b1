#include "global/refine/bundle_adjustment.hpp"

#include <ceres/autodiff_cost_function.h>
#include <ceres/iteration_callback.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/ordered_groups.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

#include <Eigen/Geometry>

#include "global/refine/reprojection_residual.hpp"

namespace srslam {
namespace {

// Camera-from-world as Ceres blocks: q (x y z w) and t.
struct PoseBlock {
  std::array<double, 4> q{};
  std::array<double, 3> t{};
};

PoseBlock to_block(const SE3& T_W_C) {
  const SE3 T_C_W = T_W_C.inverse();
  const Eigen::Quaterniond q(T_C_W.rotation().matrix());
  PoseBlock b;
  b.q = {q.x(), q.y(), q.z(), q.w()};
  b.t = {T_C_W.translation().x(), T_C_W.translation().y(), T_C_W.translation().z()};
  return b;
}

SE3 from_block(const PoseBlock& b) {
  const Eigen::Quaterniond q(b.q[3], b.q[0], b.q[1], b.q[2]);
  return SE3(SO3(q.normalized().toRotationMatrix()), Eigen::Vector3d(b.t[0], b.t[1], b.t[2])).inverse();
}

// |c − c_0| − d_0 over σ, c = −Rᵀt the camera centre of the pose: the map's scale held.
struct CentreDistanceResidual {
  Eigen::Vector3d c0;
  double d0 = 0.0, inverse_sigma = 1.0;
  template <typename T>
  bool operator()(const T* q_cw, const T* t_cw, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_cw);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_cw);
    const Eigen::Matrix<T, 3, 1> c = -(q.conjugate() * t);
    r[0] = ((c - c0.cast<T>()).norm() - T(d0)) * T(inverse_sigma);
    return true;
  }
};

// (c₂ − c₁)/T₂ − (c₁ − c₀)/T₁ over its σ, c the camera centres of three keyframes in time
// order: the change of the mean velocity between two adjacent intervals.
struct VelocityChangeResidual {
  double T1 = 1.0, T2 = 1.0, inverse_sigma = 1.0;
  template <typename T>
  bool operator()(const T* q0, const T* t0, const T* q1, const T* t1, const T* q2, const T* t2, T* r) const {
    const auto centre = [](const T* q_cw, const T* t_cw) {
      const Eigen::Map<const Eigen::Quaternion<T>> q(q_cw);
      const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_cw);
      return Eigen::Matrix<T, 3, 1>(-(q.conjugate() * t));
    };
    const Eigen::Matrix<T, 3, 1> c0 = centre(q0, t0), c1 = centre(q1, t1), c2 = centre(q2, t2);
    const Eigen::Matrix<T, 3, 1> dv = (c2 - c1) / T(T2) - (c1 - c0) / T(T1);
    for (int k = 0; k < 3; ++k) r[k] = dv[k] * T(inverse_sigma);
    return true;
  }
};

class IterationReporter final : public ceres::IterationCallback {
 public:
  explicit IterationReporter(const std::function<void(int, double)>& f) : f_(f) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (f_) f_(s.iteration, s.cost);
    return ceres::SOLVER_CONTINUE;
  }

 private:
  const std::function<void(int, double)>& f_;
};

double rms_of(const std::vector<double>& errors) {
  double sum = 0.0;
  long n = 0;
  for (const double e : errors)
    if (std::isfinite(e)) {
      sum += e * e;
      ++n;
    }
  return n > 0 ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
}

std::vector<double> errors_of(const BundleProblem& p) {
  std::vector<double> errors;
  errors.reserve(p.observations.size());
  for (const BundleObservation& o : p.observations)
    errors.push_back(reprojection_error_px(p.intrinsics, p.T_W_C[o.camera], p.points[o.point], o.pixel));
  return errors;
}

ceres::CostFunction* reprojection_cost(const Eigen::Vector2d& pixel, double sigma_px) {
  return new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 4, 3, 3, kIntrinsicsBlockSize>(
      new ReprojectionResidual{pixel, 1.0 / sigma_px});
}

}  // namespace

double reprojection_error_px(const CameraIntrinsics& intrinsics, const SE3& T_W_C, const Eigen::Vector3d& X_w,
                             const Eigen::Vector2d& pixel) {
  const Eigen::Vector3d Xc = T_W_C.inverse() * X_w;
  if (!(Xc.z() > PinholeRadTanCamera::kMinDepth)) return std::numeric_limits<double>::quiet_NaN();
  double K[kIntrinsicsBlockSize];
  intrinsics_to_block(intrinsics, K);
  double uv[2];
  project_pinhole_radtan(K, K + 4, Xc.data(), uv);
  return std::hypot(uv[0] - pixel.x(), uv[1] - pixel.y());
}

BundleReport bundle_adjust(BundleProblem* p, const BundleOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  BundleReport report;
  const auto done = [&](std::string message) {
    report.message = std::move(message);
    report.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return report;
  };
  if (p->T_W_C.size() < 2) return done("fewer than two keyframes");
  if (!(options.pixel_sigma_px > 0.0) || !(options.huber_sigmas > 0.0)) return done("σ and loss must be > 0");
  for (const BundleObservation& o : p->observations)
    if (o.camera >= p->T_W_C.size() || o.point >= p->points.size() || !o.pixel.allFinite())
      return done("an observation names no keyframe or landmark, or its pixel is not finite");
  report.errors_before_px = errors_of(*p);
  report.rms_before_px = rms_of(report.errors_before_px);

  std::vector<PoseBlock> poses;
  for (const SE3& T : p->T_W_C) poses.push_back(to_block(T));
  std::vector<std::array<double, 3>> points;
  for (const Eigen::Vector3d& X : p->points) points.push_back({X.x(), X.y(), X.z()});
  std::array<double, kIntrinsicsBlockSize> intrinsics{};
  intrinsics_to_block(p->intrinsics, intrinsics.data());

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::EigenQuaternionManifold quaternion;
  ceres::SubsetManifold fixed_distortion_tail(kIntrinsicsBlockSize, {6, 7, 8});
  const double huber = options.huber_sigmas;
  std::vector<bool> camera_used(poses.size(), false);
  for (const BundleObservation& o : p->observations) {
    // An observation that starts behind its camera would make the first evaluation fail.
    if (!std::isfinite(report.errors_before_px[&o - p->observations.data()])) continue;
    problem.AddResidualBlock(reprojection_cost(o.pixel, options.pixel_sigma_px), new ceres::HuberLoss(huber),
                             poses[o.camera].q.data(), poses[o.camera].t.data(), points[o.point].data(),
                             intrinsics.data());
    camera_used[o.camera] = true;
  }
  std::size_t gauge = 0;
  while (gauge < poses.size() && !camera_used[gauge]) ++gauge;
  if (gauge == poses.size()) return done("no observation in front of its camera");
  report.gauge_camera = gauge;
  const Eigen::Vector3d c0 = p->T_W_C[gauge].translation();
  std::size_t far = gauge;
  for (std::size_t k = 0; k < poses.size(); ++k)
    if (camera_used[k] && (p->T_W_C[k].translation() - c0).norm() > (p->T_W_C[far].translation() - c0).norm()) far = k;
  const double d0 = (p->T_W_C[far].translation() - c0).norm();
  if (far == gauge || !(d0 > 0.0)) return done("the keyframes do not move: the scale is not defined");
  report.scale_camera = far;
  problem.AddResidualBlock(
      new ceres::AutoDiffCostFunction<CentreDistanceResidual, 1, 4, 3>(new CentreDistanceResidual{c0, d0, 1e6 / d0}),
      nullptr, poses[far].q.data(), poses[far].t.data());

  if (options.motion_sigma_acc > 0.0 && p->timestamps_s.size() == poses.size()) {
    // White-noise acceleration of σ per frame interval: the mean velocities of two adjacent
    // intervals differ with variance σ²·δt·(T₁ + T₂)/2.
    const double q = options.motion_sigma_acc * options.motion_sigma_acc * options.frame_interval_s;
    for (const std::vector<std::size_t>& chain : p->motion_chains)
      for (std::size_t i = 2; i < chain.size(); ++i) {
        const std::size_t a = chain[i - 2], b = chain[i - 1], c = chain[i];
        if (!camera_used[a] || !camera_used[b] || !camera_used[c]) continue;
        const double T1 = p->timestamps_s[b] - p->timestamps_s[a], T2 = p->timestamps_s[c] - p->timestamps_s[b];
        if (!(T1 > 0.0) || !(T2 > 0.0)) continue;
        problem.AddResidualBlock(
            new ceres::AutoDiffCostFunction<VelocityChangeResidual, 3, 4, 3, 4, 3, 4, 3>(
                new VelocityChangeResidual{T1, T2, 1.0 / std::sqrt(q * 0.5 * (T1 + T2))}),
            nullptr, poses[a].q.data(), poses[a].t.data(), poses[b].q.data(), poses[b].t.data(), poses[c].q.data(),
            poses[c].t.data());
      }
  }
  for (std::size_t k = 0; k < poses.size(); ++k) {
    if (!camera_used[k]) continue;
    problem.SetManifold(poses[k].q.data(), &quaternion);
  }
  problem.SetParameterBlockConstant(poses[gauge].q.data());
  problem.SetParameterBlockConstant(poses[gauge].t.data());
  if (options.refine_intrinsics)
    problem.SetManifold(intrinsics.data(), &fixed_distortion_tail);
  else
    problem.SetParameterBlockConstant(intrinsics.data());

  // Landmarks first: the reduced system is over the keyframes only.
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (auto& X : points)
    if (problem.HasParameterBlock(X.data())) ordering->AddElementToGroup(X.data(), 0);
  for (std::size_t k = 0; k < poses.size(); ++k)
    if (camera_used[k]) {
      ordering->AddElementToGroup(poses[k].q.data(), 1);
      ordering->AddElementToGroup(poses[k].t.data(), 1);
    }
  ordering->AddElementToGroup(intrinsics.data(), 1);

  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::SPARSE_SCHUR;
  solver.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  solver.linear_solver_ordering = ordering;
  solver.max_num_iterations = options.max_iterations;
  solver.num_threads = options.threads;
  solver.function_tolerance = 1e-8;
  solver.logging_type = ceres::SILENT;
  IterationReporter reporter(options.on_iteration);
  if (options.on_iteration) solver.callbacks.push_back(&reporter);
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  report.iterations = std::max(0, static_cast<int>(summary.iterations.size()) - 1);
  report.initial_cost = summary.initial_cost;
  report.final_cost = summary.final_cost;
  if (!summary.IsSolutionUsable()) return done("bundle adjustment not usable: " + summary.message);

  for (std::size_t k = 0; k < poses.size(); ++k)
    if (camera_used[k] && k != gauge) p->T_W_C[k] = from_block(poses[k]);  // the held one keeps its bits
  for (std::size_t i = 0; i < points.size(); ++i)
    if (problem.HasParameterBlock(points[i].data())) p->points[i] = Eigen::Vector3d(points[i][0], points[i][1], points[i][2]);
  p->intrinsics = intrinsics_from_block(intrinsics.data(), p->intrinsics);
  report.errors_after_px = errors_of(*p);
  report.rms_after_px = rms_of(report.errors_after_px);
  report.usable = true;
  return done(summary.message);
}

bool localise_frame(const CameraIntrinsics& intrinsics, const std::vector<Eigen::Vector3d>& points_w,
                    const std::vector<Eigen::Vector2d>& pixels, const LocalisationOptions& options, SE3* T_W_C) {
  PoseBlock pose = to_block(*T_W_C);
  std::array<double, kIntrinsicsBlockSize> K{};
  intrinsics_to_block(intrinsics, K.data());
  std::vector<std::array<double, 3>> points;
  for (std::size_t i = 0; i < points_w.size() && i < pixels.size(); ++i)
    if (std::isfinite(reprojection_error_px(intrinsics, *T_W_C, points_w[i], pixels[i])))
      points.push_back({points_w[i].x(), points_w[i].y(), points_w[i].z()});
  if (static_cast<int>(points.size()) < options.min_points) return false;

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::EigenQuaternionManifold quaternion;
  std::size_t used = 0;
  for (std::size_t i = 0; i < points_w.size() && i < pixels.size(); ++i) {
    if (!std::isfinite(reprojection_error_px(intrinsics, *T_W_C, points_w[i], pixels[i]))) continue;
    problem.AddResidualBlock(reprojection_cost(pixels[i], options.pixel_sigma_px),
                             new ceres::HuberLoss(options.huber_sigmas), pose.q.data(), pose.t.data(),
                             points[used].data(), K.data());
    problem.SetParameterBlockConstant(points[used].data());
    ++used;
  }
  problem.SetManifold(pose.q.data(), &quaternion);
  problem.SetParameterBlockConstant(K.data());
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = options.max_iterations;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  if (!summary.IsSolutionUsable()) return false;
  *T_W_C = from_block(pose);
  return true;
}

}  // namespace srslam
