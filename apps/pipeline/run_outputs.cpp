#include "apps/pipeline/run_outputs.hpp"

#include <algorithm>
#include <cmath>

#include "apps/plots/gnuplot.hpp"
#include "common/alignment.hpp"
#include "common/map_ply.hpp"
#include "common/trajectory_metrics.hpp"

namespace srslam {

namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::floor(q * static_cast<double>(v.size() - 1) + 0.5)));
  return v[k];
}

std::vector<double> slice(const std::vector<double>& v, size_t begin, size_t end) {
  return std::vector<double>(v.begin() + static_cast<long>(std::min(begin, v.size())),
                             v.begin() + static_cast<long>(std::min(end, v.size())));
}

Trajectory trajectory_from_bases(const std::vector<SubmapFrames>& frames, const std::map<long, Sim3>& bases_in_b0,
                                 const SE3& T_W_B0, bool frames_follow_next_base,
                                 const std::map<long, Sim3>& end_poses_in_b0 = {}) {
  std::map<long, Sim3> bases;
  for (const auto& [id, T] : bases_in_b0) bases[id] = Sim3::from_se3(T_W_B0) * T;
  AssemblyOptions assembly;
  assembly.frames_follow_next_base = frames_follow_next_base;
  for (const auto& [id, T] : end_poses_in_b0) assembly.end_poses[id] = Sim3::from_se3(T_W_B0) * T;
  return to_trajectory(assemble_trajectory(frames, bases, nullptr, assembly));
}

// The bases of the odometry chain: each submap's base is its predecessor's end pose.
std::map<long, Sim3> open_loop_bases(const std::vector<Submap>& ends) {
  std::map<long, Sim3> chain;
  Sim3 T = Sim3();
  for (const Submap& s : ends) {
    chain[s.id] = T;
    T = T * Sim3::from_se3(s.end_pose_base);
  }
  return chain;
}

// The similarity that puts `est` on `gt` (identity without ground truth): monocular
// trajectories are up to scale, so a top view compares shapes only after it.
SimilarityTransform alignment_to(const Trajectory& gt, const Trajectory& est) {
  SimilarityTransform S;
  if (gt.empty()) return S;
  std::vector<StampedPose> a, b;
  for (const PosePair& p : associate_by_timestamp(gt, est, 0.01)) {
    a.push_back(est[p.est_index]);
    b.push_back(gt[p.gt_index]);
  }
  align_poses(a, b, AlignmentKind::sim3, &S);
  return S;
}

PlotSeries top_view_series(const Trajectory& t, const SimilarityTransform& A, const std::string& title,
                           const std::string& style) {
  PlotSeries s;
  s.title = title;
  s.style = style;
  for (const StampedPose& p : t) {
    const Eigen::Vector3d q = A.apply(p.position);
    s.points.push_back({q.x(), q.y()});
  }
  return s;
}

void write_top_view(const std::string& out, const Trajectory& gt, const Trajectory& est, const Trajectory& open_loop,
                    const std::vector<Eigen::Vector3d>& bases,
                    const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& loops) {
  const SimilarityTransform S = alignment_to(gt, est), S_open = alignment_to(gt, open_loop);
  std::vector<PlotSeries> top;
  if (!gt.empty()) top.push_back(top_view_series(gt, SimilarityTransform(), "ground truth", "lines lc rgb 'gray50'"));
  top.push_back(top_view_series(open_loop, S_open, "open loop", "lines lc rgb 'orange'"));
  top.push_back(top_view_series(est, S, "estimate", "lines lc rgb 'blue'"));
  PlotSeries b;
  b.title = "submap bases";
  b.style = "points pt 7 ps 0.6 lc rgb 'red'";
  for (const Eigen::Vector3d& p : bases) {
    const Eigen::Vector3d q = S.apply(p);
    b.points.push_back({q.x(), q.y()});
  }
  top.push_back(b);
  PlotSeries l;
  l.title = "loop edges";
  l.style = "lines lw 2 lc rgb 'dark-green'";
  for (const auto& [a0, c0] : loops) {
    const Eigen::Vector3d a = S.apply(a0), c = S.apply(c0);
    l.points.push_back({a.x(), a.y()});
    l.points.push_back({c.x(), c.y()});
    l.points.push_back({NAN, NAN});
  }
  if (!loops.empty()) top.push_back(l);
  PlotOptions po;
  po.title = gt.empty() ? "Top view (x-y)" : "Top view (x-y), estimates aligned to the ground truth (Sim3)";
  po.x_label = "x [m]";
  po.y_label = "y [m]";
  po.equal_axes = true;
  write_plot_png(out + "/trajectory_top.png", top, po);
}

void write_frame_time_plot(const std::string& out, const std::vector<double>& frame_ms) {
  PlotSeries t;
  t.title = "time per frame";
  t.style = "lines";
  for (size_t k = 0; k < frame_ms.size(); ++k) t.points.push_back({static_cast<double>(k), frame_ms[k]});
  PlotOptions pt;
  pt.title = "Local layer time per frame";
  pt.x_label = "frame";
  pt.y_label = "ms";
  write_plot_png(out + "/frame_time.png", {t}, pt);
}

}  // namespace

RunTrajectories assemble_run_trajectories(const GlobalMapper& mapper, const JoinedMap& joined,
                                          bool outputs_from_joining, const ClosedSubmapRecords& submaps,
                                          const SE3& T_W_B0) {
  RunTrajectories r;
  r.joined_usable = joined.usable;
  r.use_joined = joined.usable && outputs_from_joining;
  std::map<long, Sim3> graph_bases;
  for (long id : mapper.base_ids())
    if (const auto T = mapper.base_pose(id)) graph_bases[id] = *T;
  std::map<long, Sim3> joined_bases = graph_bases;
  if (joined.usable)
    for (const auto& [id, T] : joined.solve.bases) joined_bases[id] = T;
  r.bases = r.use_joined ? joined_bases : graph_bases;
  const std::map<long, Sim3> chain = open_loop_bases(submaps.ends);
  // The join moves each submap's end (its estimate of the next base) along the export's weak
  // directions, which the filter's frames know nothing of, so its frames follow the next base;
  // the pose graph keeps each end pose within a few cm of its odometry, and bending its frames
  // measured worse (docs/findings.md), so they stay rigid. The open loop's ends are its bases.
  r.open_loop = trajectory_from_bases(submaps.frames, chain, T_W_B0, false);
  r.pose_graph = trajectory_from_bases(submaps.frames, graph_bases, T_W_B0, false);
  if (joined.usable)
    r.joined = trajectory_from_bases(submaps.frames, joined_bases, T_W_B0, true, joined.solve.free_end_poses);
  r.estimate = r.use_joined ? r.joined : r.pose_graph;
  return r;
}

void write_trajectory_files(const std::string& out, const RunTrajectories& trajectories) {
  write_tum_trajectory(out + "/trajectory.txt", trajectories.estimate);
  if (trajectories.joined_usable) write_tum_trajectory(out + "/trajectory_joined.txt", trajectories.joined);
  write_tum_trajectory(out + "/trajectory_open_loop.txt", trajectories.open_loop);
}

std::vector<Eigen::Vector3d> write_run_map(const std::string& out, const GlobalMapper& mapper, const JoinedMap& joined,
                                           const RunTrajectories& trajectories, const SE3& T_W_B0) {
  std::vector<PlyPoint> ply;
  const Sim3 W = Sim3::from_se3(T_W_B0);
  if (trajectories.use_joined) {
    for (const JoinedLandmark& l : joined.landmarks) ply.push_back({W * l.position_world, l.id, 0});
  } else {
    for (const WorldLandmark& l : mapper.world_landmarks()) ply.push_back({W * l.position_world, l.id, 0});
  }
  std::vector<Eigen::Vector3d> base_positions;
  for (const auto& [id, Tb] : trajectories.bases) {
    base_positions.push_back((W * Tb).translation());
    ply.push_back({base_positions.back(), id, 1});
  }
  write_map_ply(out + "/map.ply", ply);
  return base_positions;
}

LoopEdgeOutputs loop_edge_outputs(const GlobalMapper& mapper, const std::map<long, Sim3>& bases, const SE3& T_W_B0) {
  LoopEdgeOutputs r;
  const Sim3 W = Sim3::from_se3(T_W_B0);
  for (const LoopEdge& e : mapper.accepted_loop_edges()) {
    if (bases.count(e.old_id) && bases.count(e.new_id))
      r.segments.push_back({(W * bases.at(e.old_id)).translation(), (W * bases.at(e.new_id)).translation()});
    const Eigen::Vector3d t = e.T_old_new.translation(), phi = e.T_old_new.rotation().log();
    r.edges.push_back({{"old_submap", e.old_id}, {"new_submap", e.new_id}, {"inliers", e.inliers},
                       {"rms_error_m", e.rms_error_m}, {"scale", e.T_old_new.scale()},
                       {"translation", {t.x(), t.y(), t.z()}}, {"rotation_log", {phi.x(), phi.y(), phi.z()}}});
  }
  return r;
}

void write_plots(const std::string& out, const Trajectory& gt, const Trajectory& est, const Trajectory& open_loop,
                 const std::vector<Eigen::Vector3d>& bases,
                 const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& loops,
                 const std::vector<double>& frame_ms) {
  write_top_view(out, gt, est, open_loop, bases, loops);
  write_frame_time_plot(out, frame_ms);
}

void add_frame_times(const std::vector<double>& frame_ms, nlohmann::json* summary) {
  const size_t decile = std::max<size_t>(1, frame_ms.size() / 10);
  (*summary)["frame_ms"] = {{"p50", percentile(frame_ms, 0.5)}, {"p90", percentile(frame_ms, 0.9)},
                            {"max", frame_ms.empty() ? 0.0 : *std::max_element(frame_ms.begin(), frame_ms.end())}};
  (*summary)["frame_ms_first_decile_p50"] = percentile(slice(frame_ms, 0, decile), 0.5);
  (*summary)["frame_ms_last_decile_p50"] = percentile(slice(frame_ms, frame_ms.size() - decile, frame_ms.size()), 0.5);
}

nlohmann::json joining_json(const SubmapJoinerStats& stats, const JoinedMap& joined, bool used_for_outputs) {
  const JoiningResult& jr = joined.solve;
  nlohmann::json j = {{"runs", stats.runs},
                      {"failures", stats.failures},
                      {"ms_total", stats.total_ms},
                      {"ms_max", stats.max_ms},
                      {"join_ms", stats.join_ms},
                      {"status", stats.runs > 0 ? to_string(jr.status) : "not run"},
                      {"used_for_outputs", used_for_outputs},
                      {"initial_cost", jr.initial_cost},
                      {"final_cost", jr.final_cost},
                      {"iterations", jr.iterations},
                      {"landmarks", static_cast<long>(joined.landmarks.size())},
                      {"split_landmarks", joined.split_landmarks},
                      {"submaps_with_end_pose", jr.submaps_with_end_pose},
                      {"submaps_marginalised", jr.submaps_marginalised},
                      {"skipped_submaps", static_cast<long>(jr.skipped_submap_ids.size())}};
  nlohmann::json chi2 = nlohmann::json::array();
  for (const auto& [id, c] : jr.submap_chi2)
    chi2.push_back({{"submap", id}, {"chi2", c}, {"rows", joined.submap_rows.count(id) ? joined.submap_rows.at(id) : 0}});
  j["submap_chi2"] = chi2;
  j["base_edges"] = jr.base_edges;
  nlohmann::json edges = nlohmann::json::array();
  for (const JoiningResult::BaseEdgeChi2& e : jr.base_edge_chi2)
    edges.push_back({{"from", e.from_id}, {"to", e.to_id}, {"chi2", e.chi2}});
  j["base_edge_chi2"] = edges;
  return j;
}

void add_trajectory_errors(const Trajectory& gt, double t_end_s, const RunTrajectories& trajectories,
                           nlohmann::json* summary) {
  Trajectory covered;
  for (const StampedPose& p : gt)
    if (p.timestamp_s <= t_end_s) covered.push_back(p);
  (*summary)["ate"] = metrics_to_json(evaluate_trajectory(covered, trajectories.estimate, {}));
  (*summary)["ate_open_loop"] = metrics_to_json(evaluate_trajectory(covered, trajectories.open_loop, {}));
  (*summary)["ate_pose_graph"] = metrics_to_json(evaluate_trajectory(covered, trajectories.pose_graph, {}));
  if (trajectories.joined_usable)
    (*summary)["ate_joined"] = metrics_to_json(evaluate_trajectory(covered, trajectories.joined, {}));
}

}  // namespace srslam
