#include "global/graph/trajectory_assembly.hpp"

#include <algorithm>
#include <cstddef>

namespace srslam {

SubmapFrames submap_frames(const Submap& submap) {
  SubmapFrames f;
  f.submap_id = submap.id;
  f.timestamps_s = submap.frame_timestamps_s;
  f.poses_base = submap.frame_poses_base;
  return f;
}

SE3 world_camera_pose(const Sim3& T_W_B, const SE3& T_B_C, double* scale) {
  if (scale != nullptr) *scale = T_W_B.scale();
  const Eigen::Vector3d centre = T_W_B * T_B_C.translation();
  return SE3(T_W_B.rotation() * T_B_C.rotation(), centre);
}

std::vector<WorldFramePose> assemble_trajectory(const std::vector<SubmapFrames>& submaps,
                                                const std::map<long, Sim3>& base_poses,
                                                AssemblyReport* report) {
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
    for (std::size_t k = 0; k < sub.poses_base.size(); ++k) {
      Entry e;
      e.order = s;
      e.pose.timestamp_s = sub.timestamps_s[k];
      e.pose.submap_id = sub.submap_id;
      e.pose.T_W_C = world_camera_pose(base->second, sub.poses_base[k], &e.pose.scale);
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
