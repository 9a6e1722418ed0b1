#include "apps/pipeline/submap_consistency_report.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <optional>

#include "apps/plots/gnuplot.hpp"
#include "common/chi_squared.hpp"
#include "common/so3.hpp"
#include "global/joining/submap_consistency.hpp"


namespace srslam {

namespace {

// The ground-truth pose nearest to t (gt sorted by time), false when none is within max_dt_s.
bool truth_index(const Trajectory& gt, double t, double max_dt_s, size_t* k) {
  if (gt.empty()) return false;
  const auto it = std::lower_bound(gt.begin(), gt.end(), t,
                                   [](const StampedPose& p, double x) { return p.timestamp_s < x; });
  auto best = it;
  if (it == gt.end() || (it != gt.begin() && t - std::prev(it)->timestamp_s < it->timestamp_s - t)) best = std::prev(it);
  if (std::abs(best->timestamp_s - t) > max_dt_s) return false;
  *k = static_cast<size_t>(best - gt.begin());
  return true;
}

SE3 pose_of(const StampedPose& p) { return SE3(SO3(p.orientation.normalized().toRotationMatrix()), p.position); }

// The camera's velocities in its own frame at gt[k], [v (m/s) | ω (rad/s)], by central
// differences: the motion model moves the camera by R·v·dt and turns it by Exp(ω·dt).
std::optional<Eigen::Matrix<double, 6, 1>> velocity_at(const Trajectory& gt, size_t k) {
  if (k == 0 || k + 1 >= gt.size()) return std::nullopt;
  const SE3 a = pose_of(gt[k - 1]), c = pose_of(gt[k]), b = pose_of(gt[k + 1]);
  const double dt = gt[k + 1].timestamp_s - gt[k - 1].timestamp_s;
  if (!(dt > 0)) return std::nullopt;
  Eigen::Matrix<double, 6, 1> v;
  v.head<3>() = c.rotation().matrix().transpose() * (b.translation() - a.translation()) / dt;
  v.tail<3>() = SO3(a.rotation().matrix().transpose() * b.rotation().matrix()).log() / dt;
  return v;
}

}  // namespace

nlohmann::json submap_consistency_json(const std::vector<Submap>& submaps, const Trajectory& gt,
                                       const std::map<long, Eigen::Vector3d>& points_world, double max_dt_s) {
  nlohmann::json out = nlohmann::json::array();
  std::map<long, double> last_time;  // each submap's last frame time: the next one's base
  for (const Submap& s : submaps)
    if (!s.frame_timestamps_s.empty()) last_time[s.id] = s.frame_timestamps_s.back();
  for (const Submap& s : submaps) {
    if (s.frame_timestamps_s.empty()) continue;
    // The base is the camera at the previous submap's last frame (the hand-off), or at this
    // one's first frame when it started afresh.
    const auto prev = last_time.find(s.previous_id);
    const double t_base = s.previous_id >= 0 && prev != last_time.end() ? prev->second : s.frame_timestamps_s.front();
    size_t kb = 0, ke = 0;
    if (!truth_index(gt, t_base, max_dt_s, &kb) || !truth_index(gt, s.frame_timestamps_s.back(), max_dt_s, &ke))
      continue;
    SubmapTruth truth;
    truth.T_W_B = pose_of(gt[kb]);
    truth.T_W_C_end = pose_of(gt[ke]);
    if (!points_world.empty()) truth.points_world = &points_world;
    truth.end_velocity = velocity_at(gt, ke);
    truth.start_velocity = velocity_at(gt, kb);
    SubmapConsistency c;
    if (!submap_consistency(s, truth, &c)) {
      // Nothing to compare: the export holds no information on what is checked (an empty or
      // lost record, or an end pose that only the velocities tied to the base).
      out.push_back({{"submap", s.id}, {"chi2", 0.0}, {"dof", 0}, {"inside", false}, {"no_information", true}});
      continue;
    }
    nlohmann::json row = {{"submap", c.submap},  {"chi2", c.chi2},   {"dof", c.dof},
                          {"inside", c.inside},  {"scale", c.scale}, {"with_features", c.with_features}};
    // The pose part alone as well: an aggregate χ² can hide over-confident features behind an
    // under-confident end pose, and the join needs both right.
    SubmapTruth pose_only = truth;
    pose_only.points_world = nullptr;
    SubmapConsistency p;
    if (c.with_features && submap_consistency(s, pose_only, &p)) {
      row["chi2_pose"] = p.chi2;
      row["dof_pose"] = p.dof;
    }
    out.push_back(row);
  }
  return out;
}

void write_submap_consistency_plot(const std::string& path, const nlohmann::json& consistency) {
  PlotSeries ratio{"chi2 / dof", {}, "points pt 7"}, lo{"95 % bounds / dof", {}, "lines dt 2"},
      hi{"", {}, "lines dt 2"};
  for (const nlohmann::json& c : consistency) {
    const double x = c["submap"].get<double>(), dof = c["dof"].get<double>();
    if (!(dof > 0)) continue;
    ratio.points.emplace_back(x, c["chi2"].get<double>() / dof);
    lo.points.emplace_back(x, chi_squared_quantile(0.025, dof) / dof);
    hi.points.emplace_back(x, chi_squared_quantile(0.975, dof) / dof);
  }
  PlotOptions po;
  po.title = "Submap exports against the truth";
  po.x_label = "submap";
  po.y_label = "chi2 / dof";
  po.log_y = true;
  po.horizontal_lines_y = {1.0};
  write_plot_png(path, {ratio, lo, hi}, po);
}

}  // namespace srslam
