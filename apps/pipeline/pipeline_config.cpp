#include "apps/pipeline/pipeline_config.hpp"

#include <algorithm>
#include <functional>
#include <sstream>
#include <vector>

#include "common/config.hpp"
#include "common/error.hpp"
#include "local/models/sigma_points.hpp"

namespace srslam {

namespace {

// One table of (key, reader) pairs drives both the reading and the printed defaults, so the
// two cannot disagree.
struct Key {
  std::string name, comment;
  std::function<void(ConfigReader&, PipelineConfig&)> read;
  std::function<std::string(const PipelineConfig&)> show;
};

template <typename T>
std::string str(T v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

#define SRSLAM_DOUBLE(key, field, why)                                                            \
  Key{key, why, [](ConfigReader& r, PipelineConfig& c) { c.field = r.get_double(key, c.field); }, \
      [](const PipelineConfig& c) { return str(c.field); }}
#define SRSLAM_INT(key, field, why)                                                            \
  Key{key, why, [](ConfigReader& r, PipelineConfig& c) { c.field = r.get_int(key, c.field); }, \
      [](const PipelineConfig& c) { return str(c.field); }}
#define SRSLAM_FLAG(key, field, why)                                                                      \
  Key{key, why, [](ConfigReader& r, PipelineConfig& c) { c.field = r.get_int(key, c.field ? 1 : 0) != 0; }, \
      [](const PipelineConfig& c) { return str(c.field ? 1 : 0); }}

std::vector<Key> keys() {
  return {
      Key{"filter", "local filter: srukf, srukf_dense, ukf, ekf",
          [](ConfigReader& r, PipelineConfig& c) {
            c.local.filter = r.get_string("filter", c.local.filter);
            const std::vector<std::string> names = filter_names();
            if (std::find(names.begin(), names.end(), c.local.filter) == names.end())
              throw InputError("unknown filter '" + c.local.filter + "'");
          },
          [](const PipelineConfig& c) { return c.local.filter; }},
      Key{"sigma_scheme", "paper, scaled, cubature, central",
          [](ConfigReader& r, PipelineConfig& c) {
            c.local.filter_options.sigma_scheme =
                parse_sigma_scheme(r.get_string("sigma_scheme", sigma_scheme_name(c.local.filter_options.sigma_scheme)));
          },
          [](const PipelineConfig& c) { return sigma_scheme_name(c.local.filter_options.sigma_scheme); }},
      SRSLAM_DOUBLE("sigma_pixel_px", local.filter_options.sigma_pixel_px, "measurement noise per axis"),
      SRSLAM_DOUBLE("sigma_acc_mps2", local.filter_options.motion.sigma_acc_mps2, "motion model, per axis"),
      SRSLAM_DOUBLE("sigma_alpha_radps2", local.filter_options.motion.sigma_alpha_radps2, "motion model, per axis"),
      SRSLAM_DOUBLE("initial_inverse_depth_per_m", local.filter_options.initial_inverse_depth_per_m, "rho0"),
      SRSLAM_DOUBLE("sigma_inverse_depth_per_m", local.filter_options.sigma_inverse_depth_per_m, "sigma_rho"),
      SRSLAM_INT("submap_max_features", local.max_features, "the submap closes at this many features"),
      SRSLAM_INT("lost_after_untracked_frames", local.lost_after_untracked_frames, "ends a submap as lost"),
      SRSLAM_FLAG("submap_handoff_closing_frame_features", local.handoff_features_started_at_close,
                  "1: the features started in the closing frame are handed off (and left out of that export)"),
      SRSLAM_FLAG("submap_subtract_inverse_depth_prior", local.subtract_inverse_depth_handoff_prior,
                  "1: the export subtracts the hand-off prior of inverse-depth features too; 0: counted twice"),
      SRSLAM_DOUBLE("start_sigma_vel_mps", local.start_sigma_vel_mps, "velocity prior of a fresh start"),
      SRSLAM_DOUBLE("start_sigma_angvel_radps", local.start_sigma_angvel_radps, "angular velocity prior"),
      SRSLAM_DOUBLE("gate_probability", local.tracker.gate_probability, "chi-square gate per innovation"),
      SRSLAM_INT("min_matched_for_tracked", local.tracker.min_matched_for_tracked, "frames_tracked rule"),
      SRSLAM_INT("min_visible_features", local.tracker.map.min_visible_features, "start features below this"),
      SRSLAM_INT("max_visible_features", local.tracker.map.max_visible_features, "never more visible"),
      SRSLAM_INT("max_new_features_per_frame", local.tracker.map.max_new_per_frame, ""),
      SRSLAM_INT("recall_max_visible_features", local.tracker.map.max_visible_with_recalled,
                 "recalled features (matching an older submap's) start while fewer are visible"),
      SRSLAM_INT("recall_max_new_features_per_frame", local.tracker.map.max_recalled_per_frame, ""),
      SRSLAM_FLAG("video_recall", video.recall_old_features,
                  "1: prefer corners that match an older submap's features (revisits); 0: off"),
      SRSLAM_INT("video_recall_max_hamming", video.recall_max_hamming_bits, "bits of 256"),
      SRSLAM_INT("min_attempts_before_delete", local.tracker.map.min_attempts_before_delete, ""),
      SRSLAM_DOUBLE("min_match_ratio", local.tracker.map.min_match_ratio, "delete below this"),
      SRSLAM_DOUBLE("linearity_threshold", local.tracker.map.linearity_threshold, "ID -> XYZ"),
      SRSLAM_INT("loop_skip_recent_submaps", global.skip_recent_submaps, ""),
      SRSLAM_INT("loop_min_shared_features", global.min_shared_features, ""),
      SRSLAM_INT("loop_max_candidates_per_submap", global.max_candidates_per_submap, ""),
      SRSLAM_FLAG("loop_appearance", global.appearance_loops,
                  "1: loop candidates from ORB descriptors too (video); 0: shared ids only"),
      SRSLAM_INT("loop_appearance_skip_recent_submaps", global.appearance_skip_recent_submaps, ""),
      SRSLAM_INT("loop_appearance_min_matches", global.min_appearance_matches, "descriptor matches to try a submap"),
      SRSLAM_INT("loop_appearance_max_hamming", global.appearance_index.max_hamming_distance, "bits of 256"),
      SRSLAM_DOUBLE("loop_chi2_probability", global.pose_graph.chi2_gate_probability, "loop edge gate"),
      SRSLAM_DOUBLE("odometry_log_scale_sigma", global.odometry_log_scale_sigma, "configured scale prior"),
      SRSLAM_FLAG("odometry_from_filter_end_pose", global.odometry_from_filter_end_pose,
                  "1: odometry edges weighted by the filter's end-pose marginal; 0: by the export's"),
      SRSLAM_INT("video_max_measured_features", video.max_measured_features, "per-frame budget of active searches"),
      SRSLAM_DOUBLE("video_min_ncc", video.search.min_ncc, "a match needs at least this NCC"),
      SRSLAM_DOUBLE("video_max_search_radius_px", video.search.max_search_radius_px, "search ellipses are clipped"),
      SRSLAM_DOUBLE("ransac_inlier_threshold_px", local.tracker.ransac.inlier_threshold_px, "1-point RANSAC support"),
      SRSLAM_INT("joining_max_iterations", joining.solver.max_iterations, "LM steps of the joining problem; 0: not run"),
      SRSLAM_DOUBLE("joining_handoff_log_scale_sigma", joining.handoff_log_scale_sigma,
                    "the hand-off keeps the units; <= 0: the relative scale left free"),
      SRSLAM_INT("outputs_from_joining", outputs_from_joining, "1: trajectory.txt and map.ply from the final join"),
      SRSLAM_INT("fault_update_failure_every", local.filter_options.inject_update_failure_every,
                 "testing: every n-th filter update fails its downdate and recovers; 0: never"),
      SRSLAM_DOUBLE("fault_nan_observation_fraction", faults.nan_observation_fraction,
                    "testing: this fraction of observations becomes NaN; 0: none"),
  };
}

#undef SRSLAM_DOUBLE
#undef SRSLAM_INT
#undef SRSLAM_FLAG

}  // namespace

PipelineConfig read_pipeline_config(const std::string& path) {
  PipelineConfig c;
  c.local.filter_options.sigma_pixel_px = 0.5;  // the synthetic datasets' noise
  return read_pipeline_config(path, c);
}

PipelineConfig video_pipeline_defaults() {
  PipelineConfig c;
  c.local.filter_options.sigma_pixel_px = 1.0;
  c.local.filter_options.motion.sigma_acc_mps2 = 4.0;
  c.local.filter_options.motion.sigma_alpha_radps2 = 6.0;
  c.local.filter_options.initial_inverse_depth_per_m = 1.0;
  c.local.filter_options.sigma_inverse_depth_per_m = 1.0;
  c.local.tracker.one_point_ransac = true;  // real matches can be wrong
  // Finer cells than the synthetic default (4 × 3): real views are textured unevenly (the lab
  // wall's lower third is plain floor), and a feature per 4 × 3 cell would leave fewer features
  // than the manager wants in view.
  c.local.tracker.map.grid_cols = 6;
  c.local.tracker.map.grid_rows = 4;
  return c;
}

PipelineConfig read_pipeline_config(const std::string& path, PipelineConfig c) {
  ConfigReader reader(path);
  for (const Key& k : keys()) {
    try {
      k.read(reader, c);
    } catch (const InputError& e) {
      const std::string what = e.what();
      // Errors from a reader already name the file; others (an unknown filter) get it here.
      throw InputError(what.rfind(path, 0) == 0 || path.empty() ? what : path + ": key '" + k.name + "': " + what);
    }
  }
  reader.finish();
  return c;
}

std::string default_pipeline_config_yaml() {
  const PipelineConfig c = read_pipeline_config("");
  std::string out = "%YAML:1.0\n---\n# srslam run: every tunable with its default\n";
  for (const Key& k : keys()) out += k.name + ": " + k.show(c) + (k.comment.empty() ? "" : "  # " + k.comment) + "\n";
  return out;
}

}  // namespace srslam
