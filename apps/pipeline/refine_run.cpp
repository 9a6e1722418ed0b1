#include "apps/pipeline/refine_run.hpp"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "apps/pipeline/colmap_model.hpp"
#include "apps/pipeline/finished_run.hpp"
#include "apps/pipeline/progress_bar.hpp"
#include "apps/pipeline/run_inputs.hpp"
#include "apps/pipeline/run_manifest.hpp"
#include "apps/plots/gnuplot.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "common/map_ply.hpp"
#include "common/submap_io.hpp"
#include "common/trajectory_metrics.hpp"
#include "global/graph/disjoint_sets.hpp"
#include "global/graph/trajectory_assembly.hpp"
#include "global/mapper/global_mapper.hpp"
#include "global/mapper/submap_joiner.hpp"

namespace srslam {
namespace {

using Clock = std::chrono::steady_clock;

// The finished run, read back: its inputs, its records, and its global layer replayed from them
// (the layer's state is a function of the records, docs/architecture.md).
struct FinishedRun {
  RunInputs in;
  WorldStart world;
  std::vector<Submap> submaps;
  std::map<long, Sim3> bases;  // the outputs' bases, in the first base's frame
  std::vector<LoopEdge> loops;  // accepted
};

FinishedRun read_finished_run(const std::string& dir) {
  FinishedRecords records = read_finished_records(dir);
  for (const Submap& s : records.submaps)
    if (s.frame_observations.size() != s.frame_poses_base.size())
      throw InputError(dir + "/submaps/" + submap_file_name(s.id) +
                       ": no frame observations (written before submap format 5); run the sequence again to refine it");
  FinishedRun run;
  run.in = open_run_inputs(records.options);
  run.world = world_start(run.in.data);
  run.submaps = std::move(records.submaps);
  run.bases = std::move(records.bases);
  run.loops = std::move(records.loops);
  return run;
}

// Which occurrences (submap, exported feature) are one landmark: the same id across an odometry
// link or an accepted loop's inlier ids, and the two ids of each of its descriptor pairs.
struct Tracks {
  std::map<std::pair<long, long>, std::size_t> landmark_of;  // (submap id, feature id) → landmark
  std::vector<Eigen::Vector3d> start;                         // per landmark, world
};

Tracks build_tracks(const FinishedRun& run) {
  std::map<std::pair<long, long>, std::size_t> node;
  std::vector<std::pair<long, const SubmapFeature*>> occurrence;
  std::map<long, const Submap*> by_id;
  for (const Submap& s : run.submaps) {
    by_id.emplace(s.id, &s);
    for (const SubmapFeature& f : s.features) {
      node.emplace(std::make_pair(s.id, f.id), occurrence.size());
      occurrence.emplace_back(s.id, &f);
    }
  }
  DisjointSets sets(occurrence.size());
  const auto join = [&](long a, long id_a, long b, long id_b) {
    const auto x = node.find({a, id_a}), y = node.find({b, id_b});
    if (x != node.end() && y != node.end()) sets.join(x->second, y->second);
  };
  for (const Submap& s : run.submaps)
    if (s.previous_id >= 0)
      for (const SubmapFeature& f : s.features) join(s.previous_id, f.id, s.id, f.id);
  for (const LoopEdge& e : run.loops) {
    for (const long id : e.inlier_ids) join(e.old_id, id, e.new_id, id);
    for (const auto& [x, y] : e.inlier_pairs) join(e.old_id, x, e.new_id, y);
  }
  Tracks t;
  std::map<std::size_t, std::size_t> landmark_of_root;
  const Sim3 W = Sim3::from_se3(run.world.T_W_B0);
  for (std::size_t i = 0; i < occurrence.size(); ++i) {
    const auto [submap, feature] = occurrence[i];
    const auto base = run.bases.find(submap);
    if (base == run.bases.end()) continue;
    auto [it, fresh] = landmark_of_root.emplace(sets.find(i), t.start.size());
    if (fresh) t.start.push_back(W * (base->second * feature->position_base));
    t.landmark_of.emplace(std::make_pair(submap, feature->id), it->second);
  }
  return t;
}

// One frame of the run: where it is, what it saw, whether it is a keyframe.
struct RunFrame {
  long submap = 0;
  std::size_t index = 0;  // into the submap's frames
  long frame = 0;         // the run's frame number (the source's index)
  double timestamp_s = 0.0;
  SE3 online;             // T_W_C from the run's bases
  long keyframe = -1;     // index into the problem's cameras
  long nearest_keyframe = -1;
};

struct RefineProblem {
  BundleProblem bundle;
  std::vector<RunFrame> frames;
  std::vector<long> keyframe_frame;  // per camera, its index into `frames`
  std::vector<std::size_t> landmark_of_point;  // per bundle point, its track landmark
  long observations_unmapped = 0;    // of features the export did not keep (deleted before the close)
  long observations_far = 0;         // farther than max_start_error_px from the start
  long observations_outliers = 0;    // left out of the second solve (RefineOptions::outlier_sigmas)
  long landmarks_single_view = 0;    // seen by fewer than two keyframes: not refined
};

RefineProblem build_problem(const FinishedRun& run, const Tracks& tracks, const RefineOptions& o) {
  RefineProblem r;
  r.bundle.intrinsics = run.in.data.calibration;
  const Sim3 W = Sim3::from_se3(run.world.T_W_B0);
  struct PendingObservation {
    std::size_t camera, landmark;
    Eigen::Vector2d pixel;
  };
  std::vector<PendingObservation> pending;
  for (const Submap& s : run.submaps) {
    const auto base = run.bases.find(s.id);
    if (base == run.bases.end()) continue;
    const std::vector<std::size_t> keys = select_keyframes(s, o.keyframes);
    const std::size_t first = r.frames.size();
    for (std::size_t j = 0; j < s.frame_poses_base.size(); ++j) {
      RunFrame f;
      f.submap = s.id;
      f.index = j;
      f.frame = s.first_frame + static_cast<long>(j);
      f.timestamp_s = j < s.frame_timestamps_s.size() ? s.frame_timestamps_s[j] : 0.0;
      f.online = world_camera_pose(W * base->second, s.frame_poses_base[j]);
      r.frames.push_back(f);
    }
    // A submap that starts afresh (no previous one) breaks the camera's motion.
    if (s.previous_id < 0 || r.bundle.motion_chains.empty()) r.bundle.motion_chains.emplace_back();
    for (const std::size_t j : keys) {
      const std::size_t camera = r.bundle.T_W_C.size();
      r.bundle.timestamps_s.push_back(r.frames[first + j].timestamp_s);
      r.bundle.motion_chains.back().push_back(camera);
      r.frames[first + j].keyframe = static_cast<long>(camera);
      r.keyframe_frame.push_back(static_cast<long>(first + j));
      r.bundle.T_W_C.push_back(r.frames[first + j].online);
      for (const SubmapObservation& ob : s.frame_observations[j]) {
        const auto l = tracks.landmark_of.find({s.id, ob.id});
        if (l == tracks.landmark_of.end()) {
          ++r.observations_unmapped;
          continue;
        }
        const double e = reprojection_error_px(r.bundle.intrinsics, r.bundle.T_W_C.back(), tracks.start[l->second], ob.pixel);
        if (!(e <= o.max_start_error_px)) {
          ++r.observations_far;
          continue;
        }
        pending.push_back({camera, l->second, ob.pixel});
      }
    }
    // Every frame of the submap hangs on its nearest keyframe.
    for (std::size_t j = 0; j < s.frame_poses_base.size(); ++j) {
      long best = -1;
      std::size_t best_gap = 0;
      for (const std::size_t k : keys) {
        const std::size_t gap = k > j ? k - j : j - k;
        if (best < 0 || gap < best_gap) {
          best = r.frames[first + k].keyframe;
          best_gap = gap;
        }
      }
      r.frames[first + j].nearest_keyframe = best;
    }
  }
  // Landmarks seen from at least two keyframes become points of the problem.
  std::map<std::size_t, std::set<std::size_t>> cameras_of;
  for (const PendingObservation& p : pending) cameras_of[p.landmark].insert(p.camera);
  std::map<std::size_t, std::size_t> point_of;
  for (const auto& [landmark, cameras] : cameras_of) {
    if (cameras.size() < 2) {
      ++r.landmarks_single_view;
      continue;
    }
    point_of.emplace(landmark, r.bundle.points.size());
    r.bundle.points.push_back(tracks.start[landmark]);
    r.landmark_of_point.push_back(landmark);
  }
  for (const PendingObservation& p : pending) {
    const auto point = point_of.find(p.landmark);
    if (point != point_of.end()) r.bundle.observations.push_back({p.camera, point->second, p.pixel});
  }
  return r;
}

// Every frame's refined pose: a keyframe's from the solve; any other one solved against the
// refined points it saw, started from its nearest keyframe moved as the solve moved it.
struct FramePoses {
  Trajectory trajectory;
  long localised = 0, carried = 0;  // solved alone; only moved with their keyframe
};

FramePoses refine_frames(const FinishedRun& run, const RefineProblem& r, const std::vector<SE3>& online_keyframes,
                         const Tracks& tracks, double sigma_px, double huber_sigmas) {
  std::map<std::size_t, std::size_t> point_of_landmark;
  for (std::size_t i = 0; i < r.landmark_of_point.size(); ++i) point_of_landmark.emplace(r.landmark_of_point[i], i);
  std::map<long, const Submap*> by_id;
  for (const Submap& s : run.submaps) by_id.emplace(s.id, &s);
  LocalisationOptions lo;
  lo.pixel_sigma_px = sigma_px;
  lo.huber_sigmas = huber_sigmas;
  FramePoses out;
  std::map<double, SE3> by_time;  // a timestamp in two submaps: the later submap's kept
  for (const RunFrame& f : r.frames) {
    SE3 T = f.online;
    if (f.keyframe >= 0) {
      T = r.bundle.T_W_C[static_cast<std::size_t>(f.keyframe)];
    } else if (f.nearest_keyframe >= 0) {
      const std::size_t k = static_cast<std::size_t>(f.nearest_keyframe);
      T = r.bundle.T_W_C[k] * (online_keyframes[k].inverse() * f.online);
      std::vector<Eigen::Vector3d> points;
      std::vector<Eigen::Vector2d> pixels;
      for (const SubmapObservation& ob : by_id.at(f.submap)->frame_observations[f.index]) {
        const auto l = tracks.landmark_of.find({f.submap, ob.id});
        if (l == tracks.landmark_of.end()) continue;
        const auto p = point_of_landmark.find(l->second);
        if (p == point_of_landmark.end()) continue;
        points.push_back(r.bundle.points[p->second]);
        pixels.push_back(ob.pixel);
      }
      if (localise_frame(r.bundle.intrinsics, points, pixels, lo, &T))
        ++out.localised;
      else
        ++out.carried;
    }
    by_time[f.timestamp_s] = T;
  }
  for (const auto& [t, T] : by_time) {
    StampedPose p;
    p.timestamp_s = t;
    p.position = T.translation();
    p.orientation = Eigen::Quaterniond(T.rotation().matrix());
    out.trajectory.push_back(p);
  }
  return out;
}

ColmapModel colmap_model_of(const RefineProblem& r, const std::vector<std::string>& names) {
  ColmapModel m;
  m.intrinsics = r.bundle.intrinsics;
  for (std::size_t k = 0; k < r.bundle.T_W_C.size(); ++k) m.images.push_back({names[k], r.bundle.T_W_C[k], {}});
  m.points.resize(r.bundle.points.size());
  for (std::size_t i = 0; i < r.bundle.points.size(); ++i) {
    m.points[i].id = static_cast<long>(i) + 1;
    m.points[i].position = r.bundle.points[i];
  }
  std::vector<double> error_sum(r.bundle.points.size(), 0.0);
  for (const BundleObservation& o : r.bundle.observations) {
    ColmapImage& im = m.images[o.camera];
    m.points[o.point].track.emplace_back(static_cast<long>(o.camera) + 1, static_cast<long>(im.points2d.size()));
    im.points2d.emplace_back(o.pixel, static_cast<long>(o.point) + 1);
    const double e = reprojection_error_px(r.bundle.intrinsics, r.bundle.T_W_C[o.camera], r.bundle.points[o.point], o.pixel);
    if (std::isfinite(e)) error_sum[o.point] += e;
  }
  for (std::size_t i = 0; i < m.points.size(); ++i)
    if (!m.points[i].track.empty()) m.points[i].error_px = error_sum[i] / static_cast<double>(m.points[i].track.size());
  return m;
}

// The keyframes' images under DIR/images, named as images.txt names them (image inputs only).
long write_keyframe_images(FinishedRun& run, const RefineProblem& r, const std::vector<std::string>& names,
                           const std::string& dir) {
  if (!run.in.video) return 0;
  std::map<long, std::size_t> camera_of_frame;  // the run's frame number → camera
  for (std::size_t k = 0; k < r.keyframe_frame.size(); ++k) {
    camera_of_frame.emplace(r.frames[static_cast<std::size_t>(r.keyframe_frame[k])].frame, k);
  }
  ensure_directory(dir);
  long written = 0;
  Frame frame;
  while (!camera_of_frame.empty() && run.in.vin.source->next(&frame)) {
    const auto k = camera_of_frame.find(frame.index);
    if (k == camera_of_frame.end()) continue;
    const std::string path = dir + "/" + names[k->second];
    if (!cv::imwrite(path, frame.gray)) throw InputError(path + ": cannot write the keyframe image");
    ++written;
    camera_of_frame.erase(k);
  }
  return written;
}

void write_error_plot(const std::string& path, const BundleReport& report) {
  const auto histogram = [](const std::vector<double>& errors, const std::string& title) {
    constexpr double kBin = 0.25;
    std::map<long, long> bins;
    for (const double e : errors)
      if (std::isfinite(e)) ++bins[std::min<long>(static_cast<long>(e / kBin), 40)];
    PlotSeries s;
    s.title = title;
    for (long b = 0; b <= 40; ++b) s.points.emplace_back((b + 0.5) * kBin, static_cast<double>(bins.count(b) ? bins[b] : 0));
    return s;
  };
  PlotOptions o;
  o.title = "reprojection errors at the keyframes (last bin: 10 px and more)";
  o.x_label = "error (px)";
  o.y_label = "observations";
  write_plot_png(path, {histogram(report.errors_before_px, "before"), histogram(report.errors_after_px, "after")}, o);
}

nlohmann::json ate_against(const Trajectory& gt, const Trajectory& estimate) {
  if (gt.empty() || estimate.empty()) return nullptr;
  Trajectory covered;
  for (const StampedPose& p : gt)
    if (p.timestamp_s <= estimate.back().timestamp_s + 1e-6) covered.push_back(p);
  return metrics_to_json(evaluate_trajectory(covered, estimate, {}));
}

}  // namespace

int run_refine(const RefineOptions& o) {
  const auto started = Clock::now();
  if (o.run_dir.empty()) throw InputError("refine: RUN_DIR is required");
  FinishedRun run = read_finished_run(o.run_dir);
  const Tracks tracks = build_tracks(run);
  RefineProblem problem = build_problem(run, tracks, o);
  const std::vector<SE3> online_keyframes = problem.bundle.T_W_C;
  std::vector<std::string> names;
  for (const long f : problem.keyframe_frame) {
    char name[48];
    std::snprintf(name, sizeof name, "frame_%06ld.png", problem.frames[static_cast<std::size_t>(f)].frame);
    names.emplace_back(name);
  }
  const std::string out = o.run_dir + "/refined";
  ensure_directory(out);
  ensure_directory(out + "/colmap");

  const double sigma_px = run.in.cfg.local.filter_options.sigma_pixel_px;
  BundleReport report;
  FramePoses poses;
  if (!o.colmap_only) {
    BundleOptions bo;
    bo.pixel_sigma_px = sigma_px;
    bo.huber_sigmas = o.huber_sigmas;
    bo.max_iterations = o.max_iterations;
    bo.threads = o.threads;
    bo.refine_intrinsics = o.refine_intrinsics;
    if (o.motion_prior) {
      bo.motion_sigma_acc = run.in.cfg.local.filter_options.motion.sigma_acc_mps2;
      bo.frame_interval_s = 1.0 / run.in.data.calibration.fps;
    }
    ProgressBar progress(o.max_iterations, o.progress && stderr_is_terminal());
    bo.on_iteration = [&](int iteration, double cost) {
      char note[64];
      std::snprintf(note, sizeof note, "cost %.4g", cost);
      progress.update(iteration, note);
    };
    report = bundle_adjust(&problem.bundle, bo);
    if (report.usable && o.outlier_sigmas > 0.0) {
      // A second solve without the pixels the first one could not explain (wrong matches the
      // Huber loss only damped), from where the first one ended.
      const double limit = o.outlier_sigmas * sigma_px;
      std::vector<BundleObservation> kept;
      for (std::size_t i = 0; i < problem.bundle.observations.size(); ++i)
        if (report.errors_after_px[i] <= limit) kept.push_back(problem.bundle.observations[i]);
      problem.observations_outliers = static_cast<long>(problem.bundle.observations.size() - kept.size());
      if (problem.observations_outliers > 0) {
        const BundleReport first = report;
        problem.bundle.observations = std::move(kept);
        report = bundle_adjust(&problem.bundle, bo);
        report.rms_before_px = first.rms_before_px;
        report.errors_before_px = first.errors_before_px;
        report.iterations += first.iterations;
      }
    }
    progress.finish();
    if (!report.usable) throw InputError(o.run_dir + ": " + report.message);
    poses = refine_frames(run, problem, online_keyframes, tracks, sigma_px, o.huber_sigmas);
    write_tum_trajectory(out + "/trajectory.txt", poses.trajectory);
    std::vector<PlyPoint> ply;
    for (std::size_t i = 0; i < problem.bundle.points.size(); ++i)
      ply.push_back({problem.bundle.points[i], static_cast<long>(i) + 1, 0});
    write_map_ply(out + "/map.ply", ply);
    write_error_plot(out + "/reprojection_errors.png", report);
  }
  write_colmap_text_model(out + "/colmap", colmap_model_of(problem, names));
  const long images = write_keyframe_images(run, problem, names, out + "/colmap/images");

  nlohmann::json s;
  s["completed"] = true;
  s["refined"] = !o.colmap_only;
  s["keyframes"] = static_cast<long>(problem.bundle.T_W_C.size());
  s["landmarks"] = static_cast<long>(problem.bundle.points.size());
  s["observations"] = static_cast<long>(problem.bundle.observations.size());
  s["observations_left_out"] = {{"unmapped", problem.observations_unmapped},
                                {"far_from_start", problem.observations_far},
                                {"outliers", problem.observations_outliers}};
  s["landmarks_single_view"] = problem.landmarks_single_view;
  s["colmap_images"] = images;
  if (!o.colmap_only) {
    s["reprojection_rms_px_before"] = report.rms_before_px;
    s["reprojection_rms_px_after"] = report.rms_after_px;
    s["iterations"] = report.iterations;
    s["bundle_adjustment_s"] = report.wall_s;
    s["frames"] = static_cast<long>(poses.trajectory.size());
    s["frames_localised"] = poses.localised;
    s["frames_carried_by_keyframe"] = poses.carried;
    s["refine_intrinsics"] = o.refine_intrinsics;
    const CameraIntrinsics& c = problem.bundle.intrinsics;
    s["intrinsics"] = {{"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy}, {"k1", c.k1}, {"k2", c.k2}};
    if (!run.in.gt.empty()) {
      s["ate"] = ate_against(run.in.gt, poses.trajectory);
      s["ate_online"] = ate_against(run.in.gt, read_tum_trajectory(o.run_dir + "/trajectory.txt"));
    }
  }
  s["wall_s"] = std::chrono::duration<double>(Clock::now() - started).count();
  write_file_atomically(out + "/summary.json", s.dump(2) + "\n");
  std::printf("refine: %ld keyframes, %ld landmarks, %ld observations", s["keyframes"].get<long>(),
              s["landmarks"].get<long>(), s["observations"].get<long>());
  if (!o.colmap_only)
    std::printf(", reprojection RMS %.3f → %.3f px in %d iterations", report.rms_before_px, report.rms_after_px,
                report.iterations);
  if (s.contains("ate") && s["ate"].is_object())
    std::printf(", ATE %.4f %% of the path (online %.4f %%)", s["ate"]["ate_percent_of_path"].get<double>(),
                s["ate_online"]["ate_percent_of_path"].get<double>());
  std::printf("; %.1f s\n", s["wall_s"].get<double>());
  return 0;
}

}  // namespace srslam
