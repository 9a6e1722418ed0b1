#include "apps/experiments/nees_experiment.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <set>

#include "apps/experiments/filter_experiment.hpp"
#include "local/features/tracker.hpp"
#include "common/chi_squared.hpp"
#include "common/error.hpp"
#include "common/so3.hpp"
#include "datasets/synthetic_world.hpp"

namespace srslam {

namespace {

// The camera starts at the truth of frame 0 plus a draw from the prior it is given, so the
// first NEES is itself a χ² sample and not an optimistic zero; the map starts empty.
void build_start(const Dataset& data, const NeesOptions& o, std::mt19937_64* rng, FilterState* x0,
                 Eigen::MatrixXd* P0) {
  std::normal_distribution<double> unit(0.0, 1.0);
  const auto draw = [&](double s) { return Eigen::Vector3d(s * unit(*rng), s * unit(*rng), s * unit(*rng)); };
  const StampedPose& g0 = data.groundtruth[0];
  const StampedPose& g1 = data.groundtruth[1];
  const double dt = g1.timestamp_s - g0.timestamp_s;
  const Eigen::Matrix3d R0 = g0.orientation.toRotationMatrix(), R1 = g1.orientation.toRotationMatrix();
  x0->layout.entries.clear();
  x0->x.setZero(kCameraDim);
  x0->x.segment<3>(kCamPos) = g0.position + draw(o.camera_sigma_pos_m);
  x0->R_E = R0 * SO3::exp(draw(o.camera_sigma_rot_rad)).matrix();
  // The velocities the truth had over the first step, as the constant-velocity model sees them.
  x0->x.segment<3>(kCamVel) = R0.transpose() * (g1.position - g0.position) / dt + draw(o.camera_sigma_vel_mps);
  x0->x.segment<3>(kCamAngVel) = SO3(R0.transpose() * R1).log() / dt + draw(o.camera_sigma_angvel_radps);
  P0->setZero(kCameraDim, kCameraDim);
  const double sig[4] = {o.camera_sigma_pos_m, o.camera_sigma_rot_rad, o.camera_sigma_vel_mps,
                         o.camera_sigma_angvel_radps};
  for (int b = 0; b < 4; ++b) P0->block<3, 3>(3 * b, 3 * b) = sig[b] * sig[b] * Eigen::Matrix3d::Identity();
}

struct RunTrace {
  // [filter][frame]; NaN once the filter has failed in this run.
  std::vector<std::vector<double>> nees;
  std::vector<long> recoveries;
  std::vector<bool> failed;
  std::vector<std::string> failure_what;  // why, and at which frame
  std::vector<double> ukf_srukf_diff;  // per frame, NaN where not both alive
  long realigned = 0;
  long refused = 0;  // feature operations some filter refused, undone in all
  long max_state_dim = 0;
  double visible_sum = 0;
};

RunTrace run_one(const NeesOptions& o, int run) {
  SyntheticOptions so;
  so.frames = o.frames;
  so.seed = o.seed * 1000003ULL + static_cast<uint64_t>(run);
  so.pixel_sigma_px = o.pixel_sigma_px;
  const Dataset data = simulate_scenario(o.scenario, so);
  const PinholeRadTanCamera camera(data.calibration);
  FilterOptions fo;
  fo.motion.sigma_acc_mps2 = o.model_sigma_acc_mps2;
  fo.motion.sigma_alpha_radps2 = o.model_sigma_alpha_radps2;
  fo.sigma_pixel_px = o.pixel_sigma_px;
  fo.sigma_scheme = o.sigma_scheme;
  fo.inject_update_failure_every = o.inject_update_failure_every;

  std::mt19937_64 rng(so.seed ^ 0x9e3779b97f4a7c15ULL);
  FilterState x0;
  Eigen::MatrixXd P0;
  build_start(data, o, &rng, &x0, &P0);

  const size_t F = o.filters.size();
  std::vector<std::unique_ptr<Filter>> filters;
  for (const std::string& name : o.filters) {
    filters.push_back(make_filter(name, camera, fo));
    filters.back()->initialise(x0, P0);
  }
  long ukf = -1, srukf = -1;
  for (size_t f = 0; f < F; ++f) {
    if (o.filters[f] == "ukf") ukf = static_cast<long>(f);
    if (o.filters[f] == "srukf") srukf = static_cast<long>(f);
  }

  RunTrace tr;
  tr.nees.assign(F, std::vector<double>(static_cast<size_t>(o.frames), std::nan("")));
  tr.recoveries.assign(F, 0);
  tr.failed.assign(F, false);
  tr.failure_what.assign(F, "");
  tr.ukf_srukf_diff.assign(static_cast<size_t>(o.frames), std::nan(""));
  std::vector<KnownPoint> known;
  std::set<long> known_ids;
  for (const Landmark& k : data.known_points) {
    known.push_back({k.id, k.position});
    known_ids.insert(k.id);
  }
  TrackerOptions to;
  to.gate_probability = o.gate_probability;
  to.map = o.map;
  std::vector<Filter*> ptrs;
  for (auto& f : filters) ptrs.push_back(f.get());
  Tracker tracker(ptrs, to, data.calibration.width, data.calibration.height, known);

  for (long frame = 0; frame < o.frames && tracker.any_alive(); ++frame) {
    const auto [lo, hi] = data.observations_of_frame(frame);
    FrameObservations seen;
    for (size_t i = lo; i < hi; ++i) seen[data.observations[i].landmark_id] = data.observations[i].uv;
    if (frame > 0) {
      tracker.predict(data.groundtruth[frame].timestamp_s - data.groundtruth[frame - 1].timestamp_s);
      tracker.predict_targets(seen);
      tr.visible_sum += static_cast<double>(tracker.update(frame, seen).matches.matched.size());
    }
    // NEES of the camera pose now, then the map decisions for the next frame.
    for (size_t f = 0; f < F; ++f) {
      if (tracker.failed(f)) continue;
      const double e = camera_pose_nees(*filters[f], data.groundtruth[static_cast<size_t>(frame)]);
      if (std::isfinite(e) && e >= 0) {
        tr.nees[f][static_cast<size_t>(frame)] = e;
      } else {
        tracker.retire(f, "camera-pose NEES is " + std::to_string(e) + " (covariance no longer positive definite)");
      }
    }
    if (ukf >= 0 && srukf >= 0) {
      const double a = tr.nees[static_cast<size_t>(ukf)][static_cast<size_t>(frame)];
      const double b = tr.nees[static_cast<size_t>(srukf)][static_cast<size_t>(frame)];
      if (std::isfinite(a) && std::isfinite(b)) tr.ukf_srukf_diff[static_cast<size_t>(frame)] = std::abs(a - b) / a;
    }
    std::vector<FeatureCandidate> candidates;
    for (const auto& [id, uv] : seen)
      if (!known_ids.count(id)) candidates.push_back({id, uv});
    tracker.manage(frame, candidates);
    for (Filter* f : tracker.alive())
      tr.max_state_dim = std::max<long>(tr.max_state_dim, static_cast<long>(f->state().x.size()));
  }
  for (size_t f = 0; f < F; ++f) {
    tr.recoveries[f] = tracker.recoveries(f);
    if (tracker.failed(f)) {
      tr.failed[f] = true;
      tr.failure_what[f] = tracker.failure_reason(f);
    }
  }
  tr.realigned = tracker.realigned_steps();
  tr.refused = tracker.refused_feature_operations();
  return tr;
}

}  // namespace

NeesResult run_nees_experiment(const NeesOptions& o) {
  if (o.scenario != "grid" && o.scenario != "tumble")
    throw InputError("nees: --scenario must be grid or tumble, not '" + o.scenario + "'");
  if (o.runs < 1) throw InputError("nees: --runs must be at least 1");
  if (o.threads < 1) throw InputError("nees: --threads must be at least 1 (got " + std::to_string(o.threads) + ")");
  if (o.frames < 2) throw InputError("nees: --frames must be at least 2");
  if (o.filters.empty()) throw InputError("nees: --filters is empty");
  {
    const PinholeRadTanCamera probe(synthetic_camera(false));
    std::set<std::string> unique;
    for (const std::string& f : o.filters) {
      make_filter(f, probe, {});  // throws InputError naming the unknown filter
      if (!unique.insert(f).second) throw InputError("nees: --filters names '" + f + "' twice");
    }
  }

  std::vector<RunTrace> traces(static_cast<size_t>(o.runs));
  // Runs are independent, so they are the unit of parallel work; inside a run every OpenMP
  // region gets one thread (small regions over two contending teams spend their time spinning).
#pragma omp parallel for schedule(dynamic) num_threads(std::max(1, o.threads))
  for (int run = 0; run < o.runs; ++run) {
    omp_set_num_threads(1);
    traces[static_cast<size_t>(run)] = run_one(o, run);
  }

  NeesResult r;
  r.frames = o.frames;
  r.runs = o.runs;
  r.filters = o.filters;
  // R·ANEES ~ χ²(6R) for a consistent filter: the two-sided 95% interval, divided by R.
  const double dof = 6.0 * o.runs;
  r.lower_bound = chi_squared_quantile(0.025, dof) / o.runs;
  r.upper_bound = chi_squared_quantile(0.975, dof) / o.runs;
  const size_t T = static_cast<size_t>(o.frames);
  double visible = 0;
  long update_frames = 0;
  for (const RunTrace& t : traces) {
    r.realigned_steps += t.realigned;
    r.refused_feature_operations += t.refused;
    r.max_state_dim = std::max(r.max_state_dim, t.max_state_dim);
    visible += t.visible_sum;
    update_frames += o.frames - 1;
  }
  r.mean_visible_features = visible / static_cast<double>(std::max(1L, update_frames));
  for (size_t f = 0; f < o.filters.size(); ++f) {
    NeesFilterResult fr;
    fr.anees.assign(T, std::nan(""));
    fr.runs_alive.assign(T, 0);
    for (const RunTrace& t : traces) {
      fr.recoveries += t.recoveries[f];
      if (t.failed[f]) {
        ++fr.failures;
        fr.failure_reasons.push_back("run " + std::to_string(&t - traces.data()) + ", " + t.failure_what[f]);
      }
    }
    long in = 0, counted = 0;
    double sum_all = 0;
    for (size_t k = 0; k < T; ++k) {
      double s = 0;
      int n = 0;
      for (const RunTrace& t : traces)
        if (std::isfinite(t.nees[f][k])) s += t.nees[f][k], ++n;
      fr.runs_alive[k] = n;
      if (n == 0) continue;
      fr.anees[k] = s / n;
      ++counted;
      sum_all += fr.anees[k];
      const bool inside = fr.anees[k] >= r.lower_bound && fr.anees[k] <= r.upper_bound;
      if (inside) ++in;
      if (!inside && fr.first_frame_out < 0) fr.first_frame_out = static_cast<long>(k);
    }
    fr.fraction_in_bounds = counted ? static_cast<double>(in) / counted : 0.0;
    fr.mean_anees = counted ? sum_all / counted : std::nan("");
    for (long k = static_cast<long>(T) - 1; k >= 0 && std::isfinite(fr.anees[static_cast<size_t>(k)]) &&
                                            fr.anees[static_cast<size_t>(k)] > r.upper_bound;
         --k)
      fr.sustained_exit_frame = k;
    r.per_filter.push_back(fr);
  }
  const bool both = std::count(o.filters.begin(), o.filters.end(), "ukf") && std::count(o.filters.begin(), o.filters.end(), "srukf");
  if (both) {
    r.ukf_srukf_max_norm_diff = 0;
    r.ukf_srukf_norm_diff.assign(T, 0.0);
    for (size_t k = 0; k < T; ++k)
      for (const RunTrace& t : traces)
        if (std::isfinite(t.ukf_srukf_diff[k])) {
          r.ukf_srukf_norm_diff[k] = std::max(r.ukf_srukf_norm_diff[k], t.ukf_srukf_diff[k]);
          r.ukf_srukf_max_norm_diff = std::max(r.ukf_srukf_max_norm_diff, t.ukf_srukf_diff[k]);
        }
  }
  return r;
}

}  // namespace srslam
