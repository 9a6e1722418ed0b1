#include "datasets/synthetic_world.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <random>

#include "common/error.hpp"
#include "common/so3.hpp"
#include "datasets/synthetic_paths.hpp"
#include "datasets/visibility.hpp"

namespace srslam {

namespace {

constexpr double kFps = 30.0;
constexpr double kMinDepthM = 0.3;
constexpr double kMaxRangeM = 15.0;

struct TruePose {
  Eigen::Matrix3d R;  // camera-to-world
  Eigen::Vector3d r;  // camera centre in the world
};

// Independent, reproducible streams from one seed.
std::mt19937_64 make_stream(uint64_t seed, uint64_t stream) {
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32), static_cast<uint32_t>(stream)};
  return std::mt19937_64(seq);
}

// The motion model of docs/algorithm.md §1 (constant velocity in the camera frame, velocity
// impulses n applied at mid-step), so the filters' model is exact for the truth.
TruePose constant_velocity_step(const TruePose& p, Eigen::Vector3d* v, Eigen::Vector3d* w,
                                const Eigen::Vector3d& n_v, const Eigen::Vector3d& n_w, double dt) {
  TruePose next;
  next.r = p.r + p.R * (*v + 0.5 * n_v) * dt;
  next.R = p.R * SO3::exp((*w + 0.5 * n_w) * dt).matrix();
  *v += n_v;
  *w += n_w;
  return next;
}

// ---- grid: a planar grid at 2 m, camera translating parallel to it ----
void build_grid(long frames, std::vector<Landmark>* lm, std::vector<TruePose>* poses) {
  const double speed = 0.3, depth = 2.0, spacing = 0.25;
  const double x_end = speed * frames / kFps;
  long id = 0;
  for (double x = -2.5; x <= x_end + 2.5; x += spacing)
    for (double y = -1.75; y <= 1.75 + 1e-9; y += spacing) lm->push_back({id++, Eigen::Vector3d(x, y, depth)});
  TruePose p{Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()};
  Eigen::Vector3d v(speed, 0, 0), w = Eigen::Vector3d::Zero();
  for (long f = 0; f < frames; ++f) {
    poses->push_back(p);
    p = constant_velocity_step(p, &v, &w, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 1.0 / kFps);
  }
}

// ---- tumble: random points in a cube, random accelerations, visibility kept by redrawing ----
void build_tumble(long frames, const SyntheticOptions& o, const PinholeRadTanCamera& cam, std::vector<Landmark>* lm,
                  std::vector<TruePose>* poses, SyntheticReport* report) {
  std::mt19937_64 world = make_stream(o.seed, 1), motion = make_stream(o.seed, 2);
  std::uniform_real_distribution<double> in_cube(-5.0, 5.0);
  for (long id = 0; id < 2500; ++id) lm->push_back({id, Eigen::Vector3d(in_cube(world), in_cube(world), in_cube(world))});
  const VisibilityIndex index(*lm, cam, kMaxRangeM, kMinDepthM);
  const double dt = 1.0 / kFps;
  std::normal_distribution<double> unit(0.0, 1.0);
  TruePose p{Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()};
  Eigen::Vector3d v = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
  // A draw is kept if the next pose, and the poses up to a second later at constant velocity,
  // all see enough points: looking ahead steers away from the cube's faces before it is too late.
  const auto fewest_in_view = [&](const Eigen::Vector3d& n_v, const Eigen::Vector3d& n_w) {
    Eigen::Vector3d v1 = v, w1 = w;
    TruePose q = constant_velocity_step(p, &v1, &w1, n_v, n_w, dt);
    size_t fewest = index.count_visible(q.R, q.r);
    for (int k = 1; k <= 30; ++k) {
      q = constant_velocity_step(q, &v1, &w1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), dt);
      if (k % 10 == 0) fewest = std::min(fewest, index.count_visible(q.R, q.r));
    }
    return fewest;
  };
  for (long f = 0; f < frames; ++f) {
    poses->push_back(p);
    Eigen::Vector3d best_v, best_w;
    size_t best = 0;
    bool kept = false;
    for (int attempt = 0; attempt < 100 && !kept; ++attempt) {
      Eigen::Vector3d n_v, n_w;
      for (int a = 0; a < 3; ++a) n_v(a) = o.true_sigma_acc_mps2 * dt * unit(motion);
      for (int a = 0; a < 3; ++a) n_w(a) = o.true_sigma_alpha_radps2 * dt * unit(motion);
      const size_t seen = fewest_in_view(n_v, n_w);
      if (attempt == 0 || seen > best) {
        best = seen;
        best_v = n_v;
        best_w = n_w;
      }
      kept = seen >= static_cast<size_t>(o.min_visible);
      if (!kept && report) ++report->redrawn_impulses;
    }
    if (!kept && report) ++report->forced_impulses;
    p = constant_velocity_step(p, &v, &w, best_v, best_w, dt);
  }
}

// ---- loops: walls of points in bands beside a closed path, camera looking to its right ----
void build_loop(const ClosedPath& path, long frames, const SyntheticOptions& o, std::vector<Landmark>* lm,
                std::vector<TruePose>* poses) {
  std::mt19937_64 world = make_stream(o.seed, 1);
  std::uniform_real_distribution<double> along(0.0, path.length_m()), offset(2.5, 4.5), height(-1.5, 1.5);
  const double clearance_m = 1.5;  // the figure of eight's bands cross the path at its crossing
  std::vector<Eigen::Vector2d> samples;
  for (double s = 0; s < path.length_m(); s += 0.25) samples.push_back(path.position(s));
  const long per_side = static_cast<long>(14.0 * path.length_m());
  long id = 0;
  for (int side = -1; side <= 1; side += 2)
    for (long k = 0; k < per_side; ++k) {
      const double s = along(world), d = offset(world), h = height(world);
      const Eigen::Vector2d t = path.tangent(s), left(-t.y(), t.x());
      const Eigen::Vector2d xy = path.position(s) + side * d * left;
      double nearest = 1e9;
      for (const Eigen::Vector2d& q : samples) nearest = std::min(nearest, (q - xy).norm());
      if (nearest < clearance_m) continue;
      lm->push_back({id++, Eigen::Vector3d(xy.x(), xy.y(), h)});
    }
  for (long f = 0; f < frames; ++f) {
    const double s = o.loop_speed_mps * f / kFps;
    const Eigen::Vector2d xy = path.position(s), t = path.tangent(s), left(-t.y(), t.x());
    // A gentle vertical bob keeps the path off a single plane; five periods a lap, so the
    // loop closes exactly.
    const double z = 0.15 * std::sin(2 * M_PI * 5 * s / path.length_m());
    TruePose p;
    p.r = Eigen::Vector3d(xy.x(), xy.y(), z);
    const Eigen::Vector3d z_c(-left.x(), -left.y(), 0), y_c(0, 0, -1);
    p.R.col(0) = y_c.cross(z_c);
    p.R.col(1) = y_c;
    p.R.col(2) = z_c;
    poses->push_back(p);
  }
}

long default_frames(const std::string& name, const SyntheticOptions& o) {
  if (name == "loop") return static_cast<long>(std::ceil(2 * make_circle_path(8.0).length_m() / o.loop_speed_mps * kFps));
  if (name == "figure8")
    return static_cast<long>(std::ceil(2 * make_figure_eight_path(10.0).length_m() / o.loop_speed_mps * kFps));
  return 500;
}

// The landmarks in view in frame 0 nearest the centres of the image quadrants.
std::vector<Landmark> pick_known_points(const std::vector<Landmark>& lm, const std::vector<VisibleLandmark>& seen,
                                        const CameraIntrinsics& k, int count) {
  std::vector<Landmark> out;
  std::vector<bool> taken(seen.size(), false);
  for (int q = 0; q < count && q < static_cast<int>(seen.size()); ++q) {
    const Eigen::Vector2d target(k.width * (q % 2 ? 0.75 : 0.25), k.height * ((q / 2) % 2 ? 0.75 : 0.25));
    size_t best = seen.size();
    for (size_t i = 0; i < seen.size(); ++i)
      if (!taken[i] && (best == seen.size() || (seen[i].uv - target).norm() < (seen[best].uv - target).norm())) best = i;
    taken[best] = true;
    out.push_back(lm[seen[best].index]);
  }
  return out;
}

}  // namespace

std::vector<std::string> synthetic_scenario_names() { return {"grid", "tumble", "loop", "figure8"}; }

CameraIntrinsics synthetic_camera(bool lens_distortion) {
  CameraIntrinsics k;
  k.width = 320;
  k.height = 240;
  k.fx = k.fy = 0.5 * k.width / std::tan(40.0 * M_PI / 180.0);
  k.cx = 0.5 * (k.width - 1);
  k.cy = 0.5 * (k.height - 1);
  k.fps = kFps;
  if (lens_distortion) {
    k.k1 = -0.20;
    k.k2 = 0.05;
    k.p1 = 0.0008;
    k.p2 = -0.0005;
    k.k3 = 0.0;
  }
  return k;
}

Dataset simulate_scenario(const std::string& name, const SyntheticOptions& o, SyntheticReport* report) {
  const std::vector<std::string> names = synthetic_scenario_names();
  if (std::find(names.begin(), names.end(), name) == names.end()) {
    std::string known;
    for (const std::string& n : names) known += (known.empty() ? "" : ", ") + n;
    throw InputError("--scenario: unknown scenario '" + name + "' (known: " + known + ")");
  }
  SyntheticReport local_report;
  if (!report) report = &local_report;
  *report = SyntheticReport{};
  Dataset d;
  d.calibration = synthetic_camera(o.lens_distortion);
  const PinholeRadTanCamera cam(d.calibration);
  const long frames = o.frames > 0 ? o.frames : default_frames(name, o);
  std::vector<TruePose> poses;
  if (name == "grid") build_grid(frames, &d.landmarks, &poses);
  if (name == "tumble") build_tumble(frames, o, cam, &d.landmarks, &poses, report);
  if (name == "loop") build_loop(make_circle_path(8.0), frames, o, &d.landmarks, &poses);
  if (name == "figure8") build_loop(make_figure_eight_path(10.0), frames, o, &d.landmarks, &poses);

  const VisibilityIndex index(d.landmarks, cam, name == "grid" ? 6.0 : kMaxRangeM, kMinDepthM);
  std::mt19937_64 noise = make_stream(o.seed, 3);
  std::normal_distribution<double> pixel(0.0, o.pixel_sigma_px);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  report->min_visible_seen = -1;
  for (long f = 0; f < frames; ++f) {
    const TruePose& p = poses[static_cast<size_t>(f)];
    StampedPose sp;
    sp.timestamp_s = f / kFps;
    sp.position = p.r;
    sp.orientation = Eigen::Quaterniond(p.R).normalized();
    d.groundtruth.push_back(sp);
    const std::vector<VisibleLandmark> seen = index.visible(p.R, p.r);
    if (report->min_visible_seen < 0 || static_cast<long>(seen.size()) < report->min_visible_seen)
      report->min_visible_seen = static_cast<long>(seen.size());
    if (f == 0) d.known_points = pick_known_points(d.landmarks, seen, d.calibration, o.known_point_count);
    for (const VisibleLandmark& s : seen) {
      Observation ob{f, d.landmarks[s.index].id, s.uv + Eigen::Vector2d(pixel(noise), pixel(noise))};
      // Both outlier draws are always made, so the inlier noise does not depend on the fractions.
      const double u_gross = unit(noise), u_wrong = unit(noise);
      const size_t other = static_cast<size_t>(unit(noise) * static_cast<double>(seen.size())) % seen.size();
      const Eigen::Vector2d random_px(unit(noise) * (d.calibration.width - 1), unit(noise) * (d.calibration.height - 1));
      if (u_gross < o.gross_outlier_fraction) ob.uv = random_px;
      else if (u_wrong < o.wrong_association_fraction && seen[other].index != s.index)
        ob.landmark_id = d.landmarks[seen[other].index].id;
      d.observations.push_back(ob);
    }
  }
  return d;
}

}  // namespace srslam
