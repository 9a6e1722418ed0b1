#include "global/graph/trajectory_assembly.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace srslam {

SubmapFrames submap_frames(const Submap& submap) {
  SubmapFrames f;
  f.submap_id = submap.id;
  f.previous_id = submap.previous_id;
  f.timestamps_s = submap.frame_timestamps_s;
  f.poses_base = submap.frame_poses_base;
  return f;
}

SE3 world_camera_pose(const Sim3& T_W_B, const SE3& T_B_C, double* scale) {
  if (scale != nullptr) *scale = T_W_B.scale();
  const Eigen::Vector3d centre = T_W_B * T_B_C.translation();
  return SE3(T_W_B.rotation() * T_B_C.rotation(), centre);
}

namespace {

// The frames of one submap in its base, bent towards the next base (AssemblyOptions).
std::vector<Sim3> bent_frames(const std::vector<SE3>& poses_base, const Sim3& T_B_next) {
  std::vector<Sim3> out;
  out.reserve(poses_base.size());
  if (poses_base.empty()) return out;
  // Only where the next camera is and how it is turned: the next base's scale is the unit of
  // the next submap's content, not a correction of this one's frames.
  const Sim3 next_camera(T_B_next.rotation(), T_B_next.translation(), 1.0);
  const Vector7d zeta = (next_camera * Sim3::from_se3(poses_base.back()).inverse()).log();
  std::vector<double> travelled(poses_base.size(), 0.0);
  for (std::size_t k = 1; k < poses_base.size(); ++k)
    travelled[k] = travelled[k - 1] + (poses_base[k].translation() - poses_base[k - 1].translation()).norm();
  const double path = travelled.back();
  const bool usable = zeta.allFinite() && std::isfinite(path);
  for (std::size_t k = 0; k < poses_base.size(); ++k) {
    // No path (a camera at rest): the share follows the frame count instead.
    const double alpha = !usable ? 0.0
                         : path > 0.0 ? travelled[k] / path
                                      : static_cast<double>(k) / static_cast<double>(std::max<std::size_t>(1, poses_base.size() - 1));
    out.push_back(Sim3::exp(alpha * zeta) * Sim3::from_se3(poses_base[k]));
  }
  return out;
}

}  // namespace

std::vector<WorldFramePose> assemble_trajectory(const std::vector<SubmapFrames>& submaps,
                                                const std::map<long, Sim3>& base_poses,
                                                AssemblyReport* report, const AssemblyOptions& options) {
  // Each submap's successor's base, where exactly one successor has a pose.
  std::map<long, Sim3> next_base;
  std::map<long, int> successors;
  for (const SubmapFrames& sub : submaps)
    if (sub.previous_id >= 0) ++successors[sub.previous_id];
  for (const SubmapFrames& sub : submaps) {
    const auto pose = base_poses.find(sub.submap_id);
    if (sub.previous_id >= 0 && successors[sub.previous_id] == 1 && pose != base_poses.end())
      next_base[sub.previous_id] = pose->second;
  }
  for (const auto& [id, T] : options.end_poses) next_base.emplace(id, T);
  AssemblyReport local;
  AssemblyReport& rep = report != nullptr ? *report : local;
  rep = AssemblyReport{};

  struct Entry {
    WorldFramePose pose;
    std::size_t order = 0;  // position of its submap in the input
  };
  std::vector<Entry> entries;
  for (std::size_t s = 0; s < submaps.size(); ++s) {
    const SubmapFrames& sub = submaps[s];
    const auto base = base_poses.find(sub.submap_id);
    if (base == base_poses.end()) {
      ++rep.submaps_without_pose;
      continue;
    }
    if (sub.timestamps_s.size() != sub.poses_base.size()) {
      ++rep.submaps_with_size_mismatch;
      continue;
    }
    const auto next = next_base.find(sub.submap_id);
    const std::vector<Sim3> bent = options.frames_follow_next_base && next != next_base.end()
                                       ? bent_frames(sub.poses_base, base->second.inverse() * next->second)
                                       : std::vector<Sim3>();
    for (std::size_t k = 0; k < sub.poses_base.size(); ++k) {
      Entry e;
      e.order = s;
      e.pose.timestamp_s = sub.timestamps_s[k];
      e.pose.submap_id = sub.submap_id;
      if (bent.empty()) {
        e.pose.T_W_C = world_camera_pose(base->second, sub.poses_base[k], &e.pose.scale);
      } else {
        const Sim3 T_W_C = base->second * bent[k];
        e.pose.T_W_C = SE3(T_W_C.rotation(), T_W_C.translation());
        e.pose.scale = T_W_C.scale();
      }
      entries.push_back(e);
    }
  }
  // By time, and within one timestamp by submap order, so the last of a run of equal
  // timestamps is the later submap's frame.
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.pose.timestamp_s != b.pose.timestamp_s ? a.pose.timestamp_s < b.pose.timestamp_s : a.order < b.order;
  });
  std::vector<WorldFramePose> out;
  out.reserve(entries.size());
  for (std::size_t k = 0; k < entries.size(); ++k) {
    if (k + 1 < entries.size() && entries[k + 1].pose.timestamp_s == entries[k].pose.timestamp_s) {
      ++rep.duplicate_frames;
      continue;
    }
    out.push_back(entries[k].pose);
  }
  rep.frames = static_cast<long>(out.size());
  return out;
}

Trajectory to_trajectory(const std::vector<WorldFramePose>& frames) {
  Trajectory t;
  t.reserve(frames.size());
  for (const WorldFramePose& f : frames) {
    StampedPose p;
    p.timestamp_s = f.timestamp_s;
    p.position = f.T_W_C.translation();
    p.orientation = f.T_W_C.rotation().quaternion();
    t.push_back(p);
  }
  return t;
}

}  // namespace srslam
