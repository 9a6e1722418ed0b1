#include "apps/pipeline/localise_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "apps/pipeline/finished_run.hpp"
#include "apps/pipeline/frame_prefetcher.hpp"
#include "apps/pipeline/progress_bar.hpp"
#include "apps/pipeline/stop_request.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/trajectory_metrics.hpp"
#include "local/frontend/map_localiser.hpp"

namespace srslam {

namespace {

using Clock = std::chrono::steady_clock;

// Per feature of the record, the widest angle between the directions it was seen from (the
// frames' camera centres to its estimate), in degrees.
std::map<long, double> viewing_parallax_deg(const Submap& s) {
  std::map<long, const SubmapFeature*> features;
  for (const SubmapFeature& f : s.features) features[f.id] = &f;
  std::map<long, std::vector<Eigen::Vector3d>> directions;
  for (size_t j = 0; j < s.frame_observations.size() && j < s.frame_poses_base.size(); ++j)
    for (const SubmapObservation& ob : s.frame_observations[j]) {
      const auto f = features.find(ob.id);
      if (f == features.end()) continue;
      const Eigen::Vector3d d = f->second->position_base - s.frame_poses_base[j].translation();
      if (d.norm() > 0) directions[ob.id].push_back(d.normalized());
    }
  std::map<long, double> out;
  for (const auto& [id, dirs] : directions) {
    double min_dot = 1;
    for (size_t a = 0; a < dirs.size(); ++a)
      for (size_t b = a + 1; b < dirs.size(); ++b) min_dot = std::min(min_dot, dirs[a].dot(dirs[b]));
    out[id] = std::acos(std::clamp(min_dot, -1.0, 1.0)) * 180.0 / M_PI;
  }
  return out;
}

// The saved map's landmarks in its world frame (the outputs' of a video run: the first
// camera's), each with the descriptor its feature was recognised by. A feature several
// submaps hold is taken from the last, whose estimate had the most frames.
std::vector<MapLandmark> saved_landmarks(const std::string& dir, double min_parallax_deg, long* submaps) {
  const FinishedRecords run = read_finished_records(dir);
  if (input_kind(run.options.input_dir) != InputKind::video)
    throw InputError(dir + ": the run was on an observation dataset; a map to localise in needs images (a video run)");
  std::map<long, MapLandmark> by_id;
  for (const Submap& s : run.submaps) {
    const auto base = run.bases.find(s.id);
    if (base == run.bases.end()) continue;
    std::map<long, const SubmapFeature*> features;
    for (const SubmapFeature& f : s.features) features[f.id] = &f;
    const std::map<long, double> parallax = viewing_parallax_deg(s);
    const SubmapAppearance& a = s.appearance;
    for (size_t k = 0; k < a.feature_ids.size(); ++k) {
      const auto f = features.find(a.feature_ids[k]);
      if (f == features.end() || a.descriptor_bytes != kOrbDescriptorBytes) continue;
      // A feature seen from nearly one direction has a depth the submap hardly knows: it
      // would pull a pose along the ray.
      const auto p = parallax.find(f->first);
      if (p == parallax.end() || p->second < min_parallax_deg) continue;
      MapLandmark l;
      l.id = f->first;
      l.position_world = base->second * f->second->position_base;
      std::copy_n(a.descriptors.begin() + static_cast<long>(k) * kOrbDescriptorBytes, kOrbDescriptorBytes,
                  l.descriptor.begin());
      by_id[l.id] = l;
    }
  }
  *submaps = static_cast<long>(run.submaps.size());
  std::vector<MapLandmark> out;
  for (auto& [id, l] : by_id) out.push_back(l);
  if (out.empty()) throw InputError(dir + "/submaps: no described landmark to localise against");
  return out;
}

}  // namespace

int run_localise(const LocaliseOptions& o) {
  const StopOnSignals stop_on_signals;
  const auto t_start = Clock::now();
  if (o.map_dir.empty()) throw InputError("run: --localise needs --map RUN_DIR");
  if (o.input.empty()) throw InputError("run: --input is required");
  if (o.out_dir.empty()) throw InputError("run: --out is required");
  if (o.max_frames < 0)
    throw InputError("run: --max-frames: must be ≥ 0 (0: every frame), got " + std::to_string(o.max_frames));
  namespace fs = std::filesystem;
  if (fs::exists(o.out_dir) && fs::equivalent(o.out_dir, o.map_dir))
    throw InputError("run: --out " + o.out_dir + " is the saved map; the map is never written to, give another folder");
  long submaps = 0;
  const std::vector<MapLandmark> landmarks = saved_landmarks(o.map_dir, o.min_parallax_deg, &submaps);
  if (input_kind(o.input) != InputKind::video) throw InputError(o.input + ": --localise needs a video or image input");
  VideoInput in = open_video_input(o.input, o.calib_path, o.fps);
  Trajectory gt = !o.gt_path.empty() ? read_tum_trajectory(o.gt_path) : in.groundtruth;
  const PinholeRadTanCamera camera(in.calibration);
  MapLocaliser localiser(camera, landmarks);

  ensure_directory(o.out_dir);
  nlohmann::json summary = {{"completed", false}, {"input", o.input}, {"map", o.map_dir}, {"mode", "localise"}};
  write_file_atomically(o.out_dir + "/summary.json", summary.dump(2) + "\n");

  const long announced = in.source->info().frame_count;
  ProgressBar progress(o.max_frames > 0 ? o.max_frames : std::max(0L, announced), o.progress && stderr_is_terminal());
  FramePrefetcher frames(*in.source, o.max_frames);
  Trajectory localised;
  std::vector<double> ms, inliers;
  long n = 0, guided = 0;
  double t0 = 0;
  Frame f;
  while (!stop_requested() && frames.next(&f)) {
    if (n == 0) t0 = f.timestamp_s;
    const auto c0 = Clock::now();
    const Localisation l = localiser.localise(f.gray);
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - c0).count());
    ++n;
    progress.update(n, std::to_string(localised.size()) + " localised");
    if (!l.localised) continue;
    guided += l.guided;
    inliers.push_back(l.inliers);
    StampedPose p;
    p.timestamp_s = f.timestamp_s - t0;
    p.position = l.T_W_C.translation();
    p.orientation = Eigen::Quaterniond(l.T_W_C.rotation().matrix());
    localised.push_back(p);
  }
  progress.finish();
  write_tum_trajectory(o.out_dir + "/trajectory.txt", localised);
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  summary["completed"] = !stop_requested();
  summary["frames"] = n;
  summary["frames_localised"] = static_cast<long>(localised.size());
  summary["frames_localised_guided"] = guided;
  summary["map_submaps"] = submaps;
  summary["map_landmarks"] = static_cast<long>(landmarks.size());
  summary["median_inliers"] = median(inliers);
  summary["frame_ms"] = {{"p50", median(ms)}};
  if (!gt.empty() && localised.size() >= 3) {
    Trajectory shifted = gt;
    for (StampedPose& p : shifted) p.timestamp_s -= t0;
    summary["ate"] = metrics_to_json(evaluate_trajectory(shifted, localised, {}));
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  summary["wall_s"] = wall_s;
  summary["fps"] = wall_s > 0 ? static_cast<double>(n) / wall_s : 0.0;
  write_file_atomically(o.out_dir + "/summary.json", summary.dump(2) + "\n");
  std::printf("localise: %ld frames, %zu localised in %s (%zu landmarks), %.1f frames/s\n", n, localised.size(),
              o.map_dir.c_str(), landmarks.size(), summary["fps"].get<double>());
  if (const int signal = stop_requested())
    throw RunInterrupted(o.out_dir + ": stopped after " + std::to_string(n) + " frames; trajectory.txt holds those", signal);
  return 0;
}

}  // namespace srslam
