#pragma once
// summary.json's submap_consistency and OUT/submap_consistency.png: every closed submap's
// export checked against the truth in its own base (global/joining/submap_consistency.hpp),
// with the landmarks where the dataset knows them (synthetic observations) and on the end pose
// and the hand-off velocities alone where only the camera poses are known (rendered or real
// video with ground truth); the velocities' truth is the ground-truth path's central difference.
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "common/submap.hpp"
#include "common/trajectory_io.hpp"

namespace srslam {

// A list of {submap, chi2, dof, inside, scale, with_features}, in the submaps' order. A submap
// whose export has nothing to compare is listed with dof 0 and no_information; one whose base
// or end has no ground-truth pose within max_dt_s is left out. points_world may be empty.
nlohmann::json submap_consistency_json(const std::vector<Submap>& submaps, const Trajectory& gt,
                                       const std::map<long, Eigen::Vector3d>& points_world, double max_dt_s = 1e-3);

// χ²/dof per submap beside its two-sided 95 % bounds (over dof), on a log scale.
void write_submap_consistency_plot(const std::string& path, const nlohmann::json& consistency);

}  // namespace srslam
