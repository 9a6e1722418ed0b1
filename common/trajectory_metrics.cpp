#include "common/trajectory_metrics.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace srslam {

namespace {

double rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? 0.0 : std::sqrt(s / static_cast<double>(v.size()));
}

}  // namespace

TrajectoryMetrics evaluate_trajectory(const Trajectory& gt, const Trajectory& est,
                                      const TrajectoryMetricsOptions& options) {
  const std::vector<PosePair> pairs = associate_by_timestamp(gt, est, options.max_dt_s);
  if (pairs.size() < 3)
    throw InputError("eval: only " + std::to_string(pairs.size()) +
                     " poses share a timestamp (within --max-dt) with the ground truth; need at least 3");
  std::vector<StampedPose> m_est, m_gt;
  std::vector<Eigen::Vector3d> p_est, p_gt;
  for (const PosePair& pr : pairs) {
    m_est.push_back(est[pr.est_index]);
    m_gt.push_back(gt[pr.gt_index]);
    p_est.push_back(est[pr.est_index].position);
    p_gt.push_back(gt[pr.gt_index].position);
  }
  SimilarityTransform align;
  if (!align_poses(m_est, m_gt, options.alignment, &align))
    throw InputError("eval: alignment is degenerate (the matched positions coincide)");

  TrajectoryMetrics m;
  m.matched_poses = pairs.size();
  m.scale = align.scale;
  std::vector<double> err(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) err[i] = (align.apply(p_est[i]) - p_gt[i]).norm();
  m.ate_rmse_m = rms(err);
  double sum = 0;
  for (double e : err) sum += e;
  m.ate_mean_m = sum / static_cast<double>(err.size());
  m.ate_max_m = *std::max_element(err.begin(), err.end());
  std::vector<double> sorted = err;
  std::sort(sorted.begin(), sorted.end());
  const size_t h = sorted.size() / 2;
  m.ate_median_m = sorted.size() % 2 ? sorted[h] : 0.5 * (sorted[h - 1] + sorted[h]);

  for (size_t i = 1; i < gt.size(); ++i) m.path_length_m += (gt[i].position - gt[i - 1].position).norm();
  m.ate_percent_of_path = m.path_length_m > 0 ? 100.0 * m.ate_rmse_m / m.path_length_m : 0.0;

  // RPE over pairs of matched poses a fixed ground-truth distance apart, so the figure does
  // not depend on the frame rate.
  std::vector<double> along(pairs.size(), 0.0);
  for (size_t i = 1; i < pairs.size(); ++i) along[i] = along[i - 1] + (p_gt[i] - p_gt[i - 1]).norm();
  std::vector<double> rpe_t, rpe_r;
  size_t j = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    j = std::max(j, i + 1);
    while (j < pairs.size() && along[j] - along[i] < options.rpe_delta_m) ++j;
    if (j >= pairs.size()) break;
    const StampedPose& gi = gt[pairs[i].gt_index];
    const StampedPose& gj = gt[pairs[j].gt_index];
    const StampedPose& ei = est[pairs[i].est_index];
    const StampedPose& ej = est[pairs[j].est_index];
    const Eigen::Matrix3d Rgi = gi.orientation.toRotationMatrix(), Rgj = gj.orientation.toRotationMatrix();
    const Eigen::Matrix3d Rei = align.rotation * ei.orientation.toRotationMatrix();
    const Eigen::Matrix3d Rej = align.rotation * ej.orientation.toRotationMatrix();
    const Eigen::Vector3d dg = Rgi.transpose() * (gj.position - gi.position);
    const Eigen::Vector3d de = Rei.transpose() * (align.apply(ej.position) - align.apply(ei.position));
    rpe_t.push_back((dg - de).norm());
    const Eigen::Matrix3d dR = (Rgi.transpose() * Rgj).transpose() * (Rei.transpose() * Rej);
    rpe_r.push_back(Eigen::AngleAxisd(dR).angle() * 180.0 / M_PI);
  }
  m.rpe_pairs = rpe_t.size();
  m.rpe_trans_rmse_m = rms(rpe_t);
  m.rpe_rot_rmse_deg = rms(rpe_r);
  return m;
}

nlohmann::json metrics_to_json(const TrajectoryMetrics& m) {
  return nlohmann::json{{"ate_rmse", m.ate_rmse_m},
                        {"ate_mean", m.ate_mean_m},
                        {"ate_median", m.ate_median_m},
                        {"ate_max", m.ate_max_m},
                        {"ate_percent_of_path", m.ate_percent_of_path},
                        {"path_length", m.path_length_m},
                        {"scale", m.scale},
                        {"rpe_trans_rmse", m.rpe_trans_rmse_m},
                        {"rpe_rot_deg_rmse", m.rpe_rot_rmse_deg},
                        {"rpe_pairs", m.rpe_pairs},
                        {"matched_poses", m.matched_poses}};
}

}  // namespace srslam
