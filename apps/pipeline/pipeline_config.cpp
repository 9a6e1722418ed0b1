#include "apps/pipeline/pipeline_config.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <optional>
#include <type_traits>
#include <utility>
#include <vector>

#include "apps/pipeline/run_pipeline.hpp"
#include "apps/pipeline/video_run_loop.hpp"
#include "common/config.hpp"
#include "common/error.hpp"
#include "local/models/sigma_points.hpp"

namespace srslam {

namespace {

// One setting: its key, its comment (its unit where the key's name has none), how it is read
// and printed, and its default for each input kind where that is not the options struct's own.
// `old_key` is its name in the flat files without sections, refused with this key's name.
struct Setting {
  std::string key, old_key, comment;
  std::function<void(ConfigReader&, PipelineConfig&)> read;
  std::function<std::string(const PipelineConfig&)> show;
  std::function<void(PipelineConfig&, InputKind)> set_default;
};

// A default for one input kind or both; nullopt: the options struct's.
template <typename T>
struct ByInput {
  std::optional<T> synthetic, video;
};
template <typename T>
ByInput<T> video_default(T video) {
  return {std::nullopt, video};
}

double read_value(ConfigReader& r, const std::string& key, double d) { return r.get_double(key, d); }
int read_value(ConfigReader& r, const std::string& key, int d) { return r.get_int(key, d); }
bool read_value(ConfigReader& r, const std::string& key, bool d) { return r.get_bool(key, d); }

// The shortest decimal that reads back to the same double, so that a printed config reads back
// bit for bit; in fixed notation where that is as short (40.0, not 4e+01), and with a decimal
// point, so that the file shows which settings are real numbers.
std::string show_value(double v) {
  char buf[40];
  int digits = 1;
  for (; digits < 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  const int integer_digits = v != 0 ? static_cast<int>(std::floor(std::log10(std::abs(v)))) + 1 : 1;
  std::snprintf(buf, sizeof buf, "%.*g", std::min(17, std::max(digits, integer_digits)), v);
  std::string out = buf;
  if (out.find_first_of(".e") == std::string::npos) out += ".0";
  return out;
}
std::string show_value(int v) { return std::to_string(v); }
std::string show_value(bool v) { return v ? "true" : "false"; }

// `field` is a generic lambda giving the member of a PipelineConfig (const or not).
template <typename F>
using FieldType = std::decay_t<decltype(std::declval<F>()(std::declval<PipelineConfig&>()))>;

template <typename F>
Setting setting(std::string key, std::string old_key, F field, std::string comment, ByInput<FieldType<F>> d = {}) {
  Setting s{key, std::move(old_key), std::move(comment),
            [key, field](ConfigReader& r, PipelineConfig& c) { field(c) = read_value(r, key, field(c)); },
            [field](const PipelineConfig& c) { return show_value(field(c)); }, nullptr};
  if (d.synthetic || d.video)
    s.set_default = [field, d](PipelineConfig& c, InputKind kind) {
      const auto& v = kind == InputKind::video ? d.video : d.synthetic;
      if (v) field(c) = *v;
    };
  return s;
}

#define SRSLAM_FIELD(member) [](auto& c) -> auto& { return c.member; }

std::vector<Setting> frontend_settings() {
  return {
      setting("frontend.max_measured_features", "video_max_measured_features", SRSLAM_FIELD(video.max_measured_features),
              "active searches per frame, at most (features)"),
      setting("frontend.min_ncc", "video_min_ncc", SRSLAM_FIELD(video.search.min_ncc),
              "a match needs at least this normalised cross-correlation with its patch (-1 to 1)"),
      setting("frontend.max_search_radius_px", "video_max_search_radius_px",
              SRSLAM_FIELD(video.search.max_search_radius_px), "a search ellipse is clipped to this radius"),
      setting("frontend.recall", "video_recall", SRSLAM_FIELD(video.recall_old_features),
              "true: prefer corners that match an older submap's features (revisits); false: off"),
      setting("frontend.recall_max_hamming_bits", "video_recall_max_hamming", SRSLAM_FIELD(video.recall_max_hamming_bits),
              "a recalled corner's ORB descriptor is at most this far from the old feature's (of 256 bits)"),
      setting("frontend.recall_max_visible_features", "recall_max_visible_features",
              SRSLAM_FIELD(local.tracker.map.max_visible_with_recalled),
              "recalled features start while fewer than this are visible (features)"),
      setting("frontend.recall_max_new_per_frame", "recall_max_new_features_per_frame",
              SRSLAM_FIELD(local.tracker.map.max_recalled_per_frame), "recalled features started per frame, at most"),
  };
}

Setting filter_name_setting() {
  return Setting{"filter.name", "filter", "srukf, srukf_dense, ukf or ekf",
                 [](ConfigReader& r, PipelineConfig& c) {
                   c.local.filter = r.get_string("filter.name", c.local.filter);
                   const std::vector<std::string> names = filter_names();
                   if (std::find(names.begin(), names.end(), c.local.filter) == names.end())
                     throw InputError("unknown filter '" + c.local.filter + "'");
                 },
                 [](const PipelineConfig& c) { return c.local.filter; }, nullptr};
}

Setting sigma_scheme_setting() {
  return Setting{"filter.sigma_scheme", "sigma_scheme", "sigma points of the unscented filters: paper, scaled, cubature or central",
                 [](ConfigReader& r, PipelineConfig& c) {
                   SigmaScheme& s = c.local.filter_options.sigma_scheme;
                   s = parse_sigma_scheme(r.get_string("filter.sigma_scheme", sigma_scheme_name(s)));
                 },
                 [](const PipelineConfig& c) { return sigma_scheme_name(c.local.filter_options.sigma_scheme); }, nullptr};
}

std::vector<Setting> filter_settings() {
  return {
      filter_name_setting(),
      sigma_scheme_setting(),
      setting("filter.sigma_pixel_px", "sigma_pixel_px", SRSLAM_FIELD(local.filter_options.sigma_pixel_px),
              "measurement noise the filter assumes, per image axis (synthetic: the simulated noise)",
              ByInput<double>{0.5, 1.0}),
      setting("filter.sigma_acc_mps2", "sigma_acc_mps2", SRSLAM_FIELD(local.filter_options.motion.sigma_acc_mps2),
              "motion model: linear acceleration noise per axis", video_default(4.0)),
      setting("filter.sigma_alpha_radps2", "sigma_alpha_radps2",
              SRSLAM_FIELD(local.filter_options.motion.sigma_alpha_radps2),
              "motion model: angular acceleration noise per axis", video_default(6.0)),
      setting("filter.initial_inverse_depth_per_m", "initial_inverse_depth_per_m",
              SRSLAM_FIELD(local.filter_options.initial_inverse_depth_per_m),
              "rho0: the inverse depth a new feature starts at", video_default(1.0)),
      setting("filter.sigma_inverse_depth_per_m", "sigma_inverse_depth_per_m",
              SRSLAM_FIELD(local.filter_options.sigma_inverse_depth_per_m),
              "sigma_rho: the standard deviation of that inverse depth", video_default(1.0)),
  };
}

std::vector<Setting> features_settings() {
  return {
      setting("features.min_visible", "min_visible_features", SRSLAM_FIELD(local.tracker.map.min_visible_features),
              "new features start when fewer than this were matched (features)"),
      setting("features.max_visible", "max_visible_features", SRSLAM_FIELD(local.tracker.map.max_visible_features),
              "never so many started that more than this are visible (features)"),
      setting("features.max_new_per_frame", "max_new_features_per_frame", SRSLAM_FIELD(local.tracker.map.max_new_per_frame),
              "features started per frame, at most"),
      setting("features.grid_cols", "", SRSLAM_FIELD(local.tracker.map.grid_cols),
              "image cells across; a new feature goes to a cell that has none (cells)", video_default(6)),
      setting("features.grid_rows", "", SRSLAM_FIELD(local.tracker.map.grid_rows), "image cells down (cells)",
              video_default(4)),
      setting("features.min_attempts_before_delete", "min_attempts_before_delete",
              SRSLAM_FIELD(local.tracker.map.min_attempts_before_delete),
              "frames a feature is searched for before it may be deleted"),
      setting("features.min_match_ratio", "min_match_ratio", SRSLAM_FIELD(local.tracker.map.min_match_ratio),
              "after that, deleted while matched / searched is below this (0 to 1)"),
      setting("features.linearity_threshold", "linearity_threshold", SRSLAM_FIELD(local.tracker.map.linearity_threshold),
              "an inverse-depth feature becomes XYZ when Civera et al.'s linearity index L_d is below this (unitless)"),
      setting("features.inverse_depth_from_known_points", "", SRSLAM_FIELD(local.tracker.map.inverse_depth_from_known_points),
              "true: while known points (a start target) are in view, a new feature starts at their median inverse depth, its sigma scaled alike; false: at filter.initial_inverse_depth_per_m"),
      setting("features.inverse_depth_from_map", "", SRSLAM_FIELD(local.tracker.map.inverse_depth_from_map),
              "true: the median counts the map's determined features too, and is used without known points"),
  };
}

std::vector<Setting> tracker_settings() {
  return {
      setting("tracker.gate_probability", "gate_probability", SRSLAM_FIELD(local.tracker.gate_probability),
              "chi-square(2) gate on each innovation: the probability that a right match passes (0 to 1)"),
      setting("tracker.min_matched_for_tracked", "min_matched_for_tracked", SRSLAM_FIELD(local.tracker.min_matched_for_tracked),
              "a frame is tracked when its update used at least this many features"),
      setting("tracker.one_point_ransac", "", SRSLAM_FIELD(local.tracker.one_point_ransac),
              "true: 1-point RANSAC after the gate (image matches can be wrong); false: the gate alone",
              video_default(true)),
      setting("tracker.ransac_inlier_threshold_px", "ransac_inlier_threshold_px",
              SRSLAM_FIELD(local.tracker.ransac.inlier_threshold_px),
              "1-point RANSAC: a hypothesis is supported by the matches this close to its prediction"),
  };
}

std::vector<Setting> submap_settings() {
  return {
      setting("submap.max_features", "submap_max_features", SRSLAM_FIELD(local.max_features),
              "a submap closes when its state reaches this many features"),
      setting("submap.lost_after_untracked_frames", "lost_after_untracked_frames",
              SRSLAM_FIELD(local.lost_after_untracked_frames), "this many untracked frames in a row end a submap as lost"),
      setting("submap.start_sigma_vel_mps", "start_sigma_vel_mps", SRSLAM_FIELD(local.start_sigma_vel_mps),
              "velocity prior of a submap that inherits nothing, per axis"),
      setting("submap.start_sigma_angvel_radps", "start_sigma_angvel_radps", SRSLAM_FIELD(local.start_sigma_angvel_radps),
              "angular velocity prior of such a start, per axis"),
      setting("submap.handoff_closing_frame_features", "submap_handoff_closing_frame_features",
              SRSLAM_FIELD(local.handoff_features_started_at_close),
              "true: the features started in the closing frame are handed off too (and left out of that export)"),
      setting("submap.subtract_inverse_depth_prior", "submap_subtract_inverse_depth_prior",
              SRSLAM_FIELD(local.subtract_inverse_depth_handoff_prior),
              "true: the export subtracts the hand-off prior of inverse-depth features too; false: counted twice"),
  };
}

std::vector<Setting> loops_settings() {
  return {
      setting("loops.skip_recent_submaps", "loop_skip_recent_submaps", SRSLAM_FIELD(global.skip_recent_submaps),
              "shared-id candidates: this many submaps just before the current one are not tried (submaps)"),
      setting("loops.min_shared_features", "loop_min_shared_features", SRSLAM_FIELD(global.min_shared_features),
              "shared-id candidates share at least this many feature ids"),
      setting("loops.max_candidates_per_submap", "loop_max_candidates_per_submap",
              SRSLAM_FIELD(global.max_candidates_per_submap), "shared-id candidates tried per closed submap, at most"),
      setting("loops.appearance", "loop_appearance", SRSLAM_FIELD(global.appearance_loops),
              "true: candidates from ORB descriptors too (image inputs); false: shared ids only"),
      setting("loops.appearance_skip_recent_submaps", "loop_appearance_skip_recent_submaps",
              SRSLAM_FIELD(global.appearance_skip_recent_submaps),
              "appearance candidates: this many submaps just before the current one are not tried (submaps)"),
      setting("loops.appearance_min_matches", "loop_appearance_min_matches", SRSLAM_FIELD(global.min_appearance_matches),
              "descriptor matches needed to try a submap"),
      setting("loops.appearance_max_hamming_bits", "loop_appearance_max_hamming",
              SRSLAM_FIELD(global.appearance_index.max_hamming_distance),
              "a descriptor match is at most this far (of 256 bits)"),
      setting("loops.chi2_probability", "loop_chi2_probability", SRSLAM_FIELD(global.pose_graph.chi2_gate_probability),
              "chi-square gate of a loop edge in the pose graph: the probability that a right loop passes (0 to 1)"),
  };
}

std::vector<Setting> global_layer_settings() {
  return {
      setting("odometry.log_scale_sigma", "odometry_log_scale_sigma", SRSLAM_FIELD(global.odometry_log_scale_sigma),
              "sigma of an odometry edge's log scale: the scale drift allowed per submap (unitless)"),
      setting("odometry.from_filter_end_pose", "odometry_from_filter_end_pose",
              SRSLAM_FIELD(global.odometry_from_filter_end_pose),
              "true: odometry edges weighted by the filter's end-pose marginal; false: by the export's"),
      setting("joining.max_iterations", "joining_max_iterations", SRSLAM_FIELD(joining.solver.max_iterations),
              "Levenberg-Marquardt iterations of the joining problem; 0: not run"),
      setting("joining.after_loops", "", SRSLAM_FIELD(join_after_loops),
              "true: the joining problem is also solved after every update that accepts a loop; false: once, at "
              "the end (the outputs read only the final join, which starts from the pose graph either way)"),
      setting("joining.handoff_log_scale_sigma", "joining_handoff_log_scale_sigma",
              SRSLAM_FIELD(joining.handoff_log_scale_sigma),
              "sigma of the hand-off's relative log scale (unitless); <= 0: the relative scale left free"),
      setting("joining.tie_descriptor_pairs", "", SRSLAM_FIELD(joining.tie_descriptor_pairs),
              "true: each descriptor pair of an accepted loop (video) ties its two landmarks in the join (a slower solve); false: such a loop enters as a base edge (joining.edges_for_descriptor_loops)"),
      setting("joining.edges_for_descriptor_loops", "", SRSLAM_FIELD(joining.edges_for_descriptor_loops),
              "true: an accepted loop that no shared feature id carries (and whose pairs are not tied) enters the join as its pose-graph edge between the two bases; false: such loops give the join nothing"),
      setting("output.from_joining", "outputs_from_joining", SRSLAM_FIELD(outputs_from_joining),
              "true: trajectory.txt and map.ply from the final join; false: from the pose graph"),
  };
}

#undef SRSLAM_FIELD

// Every setting, in the order of the printed file.
const std::vector<Setting>& settings() {
  static const std::vector<Setting> all = [] {
    std::vector<Setting> out;
    for (auto part : {frontend_settings, filter_settings, features_settings, tracker_settings, submap_settings,
                      loops_settings, global_layer_settings})
      for (Setting& s : part()) out.push_back(std::move(s));
    return out;
  }();
  return all;
}

// The sections, in the order of the printed file, with what each holds.
const std::vector<std::pair<std::string, std::string>>& sections() {
  static const std::vector<std::pair<std::string, std::string>> all = {
      {"frontend", "The video front end (image inputs only): active search, and recall of older submaps' features."},
      {"filter", "The local filter: which one, its sigma points, its noises, a new feature's inverse-depth prior."},
      {"features", "Map management: when and where features start, when they are deleted or become XYZ."},
      {"tracker", "The tracker: the innovation gate, 1-point RANSAC, when a frame counts as tracked."},
      {"submap", "Submaps: the bound, the lost rule, a fresh start's priors, the hand-off and the export."},
      {"loops", "Loop candidates (shared feature ids, ORB appearance) and the gate of a loop edge."},
      {"odometry", "Odometry edges of the pose graph: their weighting and scale prior."},
      {"joining", "The joining problem, after accepted loops and at the end of the run."},
      {"output", "What the outputs are computed from."},
  };
  return all;
}

// The test hooks that were keys of the flat files, and what replaced them.
const std::vector<std::pair<std::string, std::string>>& former_test_keys() {
  static const std::vector<std::pair<std::string, std::string>> all = {
      {"fault_update_failure_every", "srslam run --inject-update-failure-every N"},
      {"fault_nan_observation_fraction", "srslam run --inject-nan-observations FRACTION"},
  };
  return all;
}

void refuse_flat_keys(const ConfigReader& reader) {
  for (const Setting& s : settings())
    if (!s.old_key.empty()) reader.refuse_key(s.old_key, "is now '" + s.key + "'");
  for (const auto& [key, replacement] : former_test_keys())
    reader.refuse_key(key, "is a test hook, not a setting: '" + replacement + "'");
}

}  // namespace

InputKind input_kind(const std::string& input) {
  return is_observation_dataset(input) ? InputKind::synthetic : InputKind::video;
}

PipelineConfig pipeline_defaults(InputKind kind) {
  PipelineConfig c;
  for (const Setting& s : settings())
    if (s.set_default) s.set_default(c, kind);
  return c;
}

PipelineConfig video_pipeline_defaults() { return pipeline_defaults(InputKind::video); }

PipelineConfig read_pipeline_config(const std::string& path, InputKind kind) {
  PipelineConfig c = pipeline_defaults(kind);
  ConfigReader reader(path);
  refuse_flat_keys(reader);
  for (const Setting& s : settings()) {
    try {
      s.read(reader, c);
    } catch (const InputError& e) {
      const std::string what = e.what();
      // Errors from a reader already name the file; others (an unknown filter) get it here.
      throw InputError(what.rfind(path, 0) == 0 || path.empty() ? what : path + ": key '" + s.key + "': " + what);
    }
  }
  reader.finish();
  return c;
}

PipelineConfig run_pipeline_config(const RunOptions& o) {
  PipelineConfig c = read_pipeline_config(o.config_path, input_kind(o.input_dir));
  c.faults = o.faults;
  c.local.filter_options.inject_update_failure_every = o.faults.update_failure_every;
  return c;
}

std::string pipeline_config_yaml(const PipelineConfig& c, const std::string& about) {
  std::string out = "%YAML:1.0\n---\n# srslam run --config FILE: every setting of a run, commented.\n# " + about +
                    "\n# A key left out keeps its default; a key the run does not know is an error.\n";
  for (const auto& [section, what] : sections()) {
    out += "\n# " + what + "\n" + section + ":\n";
    for (const Setting& s : settings()) {
      if (s.key.compare(0, section.size() + 1, section + ".") != 0) continue;
      out += "  # " + s.comment + "\n  " + s.key.substr(section.size() + 1) + ": " + s.show(c) + "\n";
    }
  }
  return out;
}

std::string run_pipeline_config_yaml(const RunOptions& o) {
  if (!o.input_dir.empty() && !std::filesystem::exists(o.input_dir))
    throw InputError(o.input_dir + ": no such file or folder");
  const InputKind kind = o.input_dir.empty() ? InputKind::synthetic : input_kind(o.input_dir);
  std::string about = o.input_dir.empty()
                          ? "The defaults of a synthetic observation dataset (no --input given; an image input has "
                            "others, see --input)"
                          : std::string(kind == InputKind::video ? "The defaults of an image input"
                                                                 : "The defaults of a synthetic observation dataset") +
                                " (--input " + o.input_dir + ")";
  if (!o.config_path.empty()) about += ", with the settings of " + o.config_path;
  return pipeline_config_yaml(read_pipeline_config(o.config_path, kind), about + ".");
}

}  // namespace srslam
