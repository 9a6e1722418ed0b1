// ConfigReader: typed keys with defaults, keys in sections, and every mistake in a settings file
// reported as an InputError naming the file and the key. PipelineConfig: the settings table of
// `srslam run` (defaults per input, the printed file reads back, the flat keys are refused).
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "apps/pipeline/pipeline_config.hpp"
#include "common/config.hpp"
#include "common/error.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;


const char* const kSettings =
    "%YAML:1.0\n"
    "filter.sigma_acc_mps2: 1.5\n"
    "filter.max_iterations: 7\n"
    "filter.whole_real: 3.0\n"
    "run.verbose: true\n"
    "run.quiet: false\n"
    "run.one: 1\n"
    "run.zero: 0\n"
    "run.two: 2\n"
    "run.name: \"tumble\"\n"
    "run.bare_word: maybe\n"
    "run.not_finite: .nan\n";

class Config : public TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    settings_ = write("settings.yaml", kSettings);
  }
  std::string write(const std::string& name, const std::string& text) const { return write_text(name, text); }

  std::string settings_;
};

TEST_F(Config, ReadsKnownKeysOfEachType) {
  ConfigReader c(settings_);
  EXPECT_EQ(c.path(), settings_);
  EXPECT_EQ(c.get_double("filter.sigma_acc_mps2", -1.0), 1.5);
  EXPECT_EQ(c.get_double("filter.max_iterations", -1.0), 7.0);  // an integer is a number too
  EXPECT_EQ(c.get_int("filter.max_iterations", -1), 7);
  EXPECT_EQ(c.get_bool("run.verbose", false), true);
  EXPECT_EQ(c.get_bool("run.quiet", true), false);
  EXPECT_EQ(c.get_bool("run.one", false), true);
  EXPECT_EQ(c.get_bool("run.zero", true), false);
  EXPECT_EQ(c.get_string("run.name", "grid"), "tumble");
  EXPECT_EQ(c.get_string("run.bare_word", ""), "maybe");
}

TEST_F(Config, AbsentKeysGiveDefaults) {
  ConfigReader c(settings_);
  EXPECT_EQ(c.get_double("filter.absent", 2.25), 2.25);
  EXPECT_EQ(c.get_int("filter.absent_int", -42), -42);
  EXPECT_EQ(c.get_bool("run.absent", true), true);
  EXPECT_EQ(c.get_bool("run.absent", false), false);
  EXPECT_EQ(c.get_string("run.absent_name", "loop"), "loop");
}

TEST_F(Config, FinishAcceptsWhenEveryKeyWasRead) {
  const std::string path = write("small.yaml", "%YAML:1.0\na.x: 1.0\nb.y: 2\n");
  ConfigReader c(path);
  EXPECT_EQ(c.get_double("a.x", 0.0), 1.0);
  EXPECT_EQ(c.get_int("b.y", 0), 2);
  EXPECT_EQ(c.get_int("c.absent", 3), 3);
  EXPECT_NO_THROW(c.finish());
}

TEST_F(Config, FinishNamesTheUnknownKey) {
  const std::string path = write("typo.yaml", "%YAML:1.0\nfilter.sigma_acc_mps2: 1.0\nfilter.sigma_acc_mps: 2.0\n");
  ConfigReader c(path);
  EXPECT_EQ(c.get_double("filter.sigma_acc_mps2", 0.0), 1.0);
  const std::string e = input_error_of([&] { c.finish(); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("'filter.sigma_acc_mps'"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown"), std::string::npos) << e;
}

TEST_F(Config, WrongTypesNameTheKey) {
  ConfigReader c(settings_);
  const auto expect_names = [&](const std::string& key, const std::function<void()>& call) {
    SCOPED_TRACE("key " + key);
    const std::string e = input_error_of(call);
    EXPECT_NE(e.find(settings_), std::string::npos) << e;
    EXPECT_NE(e.find("'" + key + "'"), std::string::npos) << e;
  };
  expect_names("run.name", [&] { c.get_double("run.name", 0.0); });
  expect_names("run.not_finite", [&] { c.get_double("run.not_finite", 0.0); });
  expect_names("filter.sigma_acc_mps2", [&] { c.get_int("filter.sigma_acc_mps2", 0); });
  expect_names("filter.whole_real", [&] { c.get_int("filter.whole_real", 0); });
  expect_names("run.name", [&] { c.get_int("run.name", 0); });
  expect_names("run.bare_word", [&] { c.get_bool("run.bare_word", false); });
  expect_names("filter.sigma_acc_mps2", [&] { c.get_bool("filter.sigma_acc_mps2", false); });
  expect_names("run.two", [&] { c.get_bool("run.two", false); });  // only 0 and 1 are booleans
  expect_names("filter.max_iterations", [&] { c.get_string("filter.max_iterations", ""); });
}

TEST_F(Config, UnparsableFileNamesThePath) {
  const std::string path = write("broken.yaml", "%YAML:1.0\nfilter.a: [1.0, 2.0\nfilter.b: {x: 1\n");
  const std::string e = input_error_of([&] { ConfigReader c(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
}

TEST_F(Config, TopLevelSequenceNamesThePath) {
  const std::string path = write("list.yaml", "%YAML:1.0\n- 1\n- 2\n");
  const std::string e = input_error_of([&] { ConfigReader c(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
}

TEST_F(Config, MissingFileNamesThePath) {
  const std::string path = (dir_ / "absent.yaml").string();
  const std::string e = input_error_of([&] { ConfigReader c(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
}

// Found by fuzz_config: an empty document made keys() throw a cv::Exception, and a damaged
// key made OpenCV's parser throw std::length_error; neither was an InputError.
TEST_F(Config, EmptyDocumentGivesDefaults) {
  ConfigReader c(write("empty.yaml", "%YAML:1.0\n"));
  EXPECT_EQ(c.get_double("filter.sigma_acc_mps2", 0.5), 0.5);
  EXPECT_NO_THROW(c.finish());
}

TEST_F(Config, ParserFailureOutsideOpenCvExceptionsNamesThePath) {
  const std::string path = write("damaged_key.yaml", "%YAML:1.\n{ :");
  const std::string e = input_error_of([&] { ConfigReader c(path); });
  EXPECT_EQ(e.rfind(path + ": ", 0), 0u) << e;
}

TEST_F(Config, EmptyPathGivesDefaults) {
  ConfigReader c("");
  EXPECT_EQ(c.path(), "");
  EXPECT_EQ(c.get_double("filter.sigma_acc_mps2", 0.5), 0.5);
  EXPECT_EQ(c.get_int("filter.max_iterations", 10), 10);
  EXPECT_EQ(c.get_bool("run.verbose", true), true);
  EXPECT_EQ(c.get_string("run.name", "grid"), "grid");
  EXPECT_NO_THROW(c.finish());
}

TEST_F(Config, ReadsKeysInSections) {
  const std::string path = write("sections.yaml",
                                 "%YAML:1.0\n---\n# a comment\nsubmap:\n  # another\n  max_features: 40\n  lost: true\n"
                                 "filter:\n  name: ukf\n  nested:\n    deep: 2.5\nflat.key: 3\nempty: {}\n");
  ConfigReader c(path);
  EXPECT_EQ(c.keys(), (std::vector<std::string>{"filter.name", "filter.nested.deep", "flat.key", "submap.lost",
                                                "submap.max_features"}));
  EXPECT_EQ(c.get_int("submap.max_features", 0), 40);
  EXPECT_EQ(c.get_bool("submap.lost", false), true);
  EXPECT_EQ(c.get_string("filter.name", ""), "ukf");
  EXPECT_EQ(c.get_double("filter.nested.deep", 0.0), 2.5);
  EXPECT_EQ(c.get_int("flat.key", 0), 3);  // a dotted key written flat is the same key
  EXPECT_EQ(c.get_int("submap.absent", 7), 7);
  EXPECT_NO_THROW(c.finish());
}

TEST_F(Config, ReadsSectionsOfAJsonFile) {
  ConfigReader c(write("sections.json", "{\"submap\": {\"max_features\": 40}, \"filter\": {\"name\": \"ukf\"}}"));
  EXPECT_EQ(c.get_int("submap.max_features", 0), 40);
  EXPECT_EQ(c.get_string("filter.name", ""), "ukf");
  EXPECT_NO_THROW(c.finish());
}

TEST_F(Config, UnknownKeysInAndOutOfSectionsAreNamed) {
  const auto unknown = [&](const std::string& text, const std::string& key) {
    SCOPED_TRACE(text);
    const std::string path = write("unknown.yaml", "%YAML:1.0\n" + text);
    ConfigReader c(path);
    c.get_int("submap.max_features", 0);
    EXPECT_EQ(input_error_of([&] { c.finish(); }), path + ": unknown key '" + key + "'");
  };
  unknown("submap:\n  max_featurs: 40\n", "submap.max_featurs");
  unknown("submapp:\n  max_features: 40\n", "submapp.max_features");
  unknown("submap: 40\n", "submap");
  unknown("submap:\n  max_features: 40\n  inner:\n    x: 1\n", "submap.inner.x");
}

TEST_F(Config, AKeyWrittenFlatAndInItsSectionIsRefused) {
  const std::string path = write("twice.yaml", "%YAML:1.0\nsubmap:\n  max_features: 40\nsubmap.max_features: 30\n");
  EXPECT_EQ(input_error_of([&] { ConfigReader c(path); }), path + ": key 'submap.max_features' is given twice");
}

TEST_F(Config, RefusedKeySaysWhy) {
  const std::string path = write("old.yaml", "%YAML:1.0\nold_name: 1\n");
  ConfigReader c(path);
  EXPECT_NO_THROW(c.refuse_key("other_name", "is now 'x.y'"));
  EXPECT_EQ(input_error_of([&] { c.refuse_key("old_name", "is now 'x.y'"); }), path + ": key 'old_name' is now 'x.y'");
}

class RunConfig : public Config {
 protected:
  // The printed file of `c`, written to `name` and read back as a config of `kind`.
  PipelineConfig read_back(const PipelineConfig& c, const std::string& name, InputKind kind) const {
    return read_pipeline_config(write(name, pipeline_config_yaml(c, "test")), kind);
  }
};

// The printed file sets every setting: read back, over either input's defaults, it prints the
// same text (every field of the table), and the values the run reads compare equal.
TEST_F(RunConfig, PrintedFileReadsBackToTheSameSettings) {
  for (const InputKind kind : {InputKind::synthetic, InputKind::video}) {
    const PipelineConfig defaults = pipeline_defaults(kind);
    const std::string text = pipeline_config_yaml(defaults, "test");
    for (const InputKind over : {InputKind::synthetic, InputKind::video}) {
      const PipelineConfig back = read_back(defaults, "printed.yaml", over);
      EXPECT_EQ(pipeline_config_yaml(back, "test"), text);
      EXPECT_EQ(back.local.filter_options.sigma_pixel_px, defaults.local.filter_options.sigma_pixel_px);
      EXPECT_EQ(back.local.tracker.one_point_ransac, defaults.local.tracker.one_point_ransac);
      EXPECT_EQ(back.local.tracker.map.grid_cols, defaults.local.tracker.map.grid_cols);
      EXPECT_EQ(back.joining.handoff_log_scale_sigma, defaults.joining.handoff_log_scale_sigma);
    }
  }
}

// Values that need all 17 digits come back bit for bit.
TEST_F(RunConfig, PrintedNumbersReadBackExactly) {
  PipelineConfig c = pipeline_defaults(InputKind::synthetic);
  c.local.filter_options.sigma_pixel_px = 0.1 + 0.2;
  c.global.odometry_log_scale_sigma = 1e-300;
  c.video.search.max_search_radius_px = 123456789012.5;
  c.local.tracker.map.min_match_ratio = -0.0;
  const PipelineConfig back = read_back(c, "digits.yaml", InputKind::synthetic);
  EXPECT_EQ(back.local.filter_options.sigma_pixel_px, 0.1 + 0.2);
  EXPECT_EQ(back.global.odometry_log_scale_sigma, 1e-300);
  EXPECT_EQ(back.video.search.max_search_radius_px, 123456789012.5);
  EXPECT_EQ(pipeline_config_yaml(back, "test"), pipeline_config_yaml(c, "test"));
}

// The defaults that differ between the inputs come from the table; the rest are the options
// structs' own.
TEST_F(RunConfig, DefaultsPerInput) {
  const PipelineConfig s = read_pipeline_config(""), v = video_pipeline_defaults();
  EXPECT_EQ(s.local.filter_options.sigma_pixel_px, 0.5);
  EXPECT_EQ(v.local.filter_options.sigma_pixel_px, 1.0);
  EXPECT_EQ(s.local.filter_options.motion.sigma_acc_mps2, 1.0);
  EXPECT_EQ(v.local.filter_options.motion.sigma_acc_mps2, 4.0);
  EXPECT_EQ(s.local.filter_options.motion.sigma_alpha_radps2, 1.0);
  EXPECT_EQ(v.local.filter_options.motion.sigma_alpha_radps2, 6.0);
  EXPECT_EQ(v.local.filter_options.initial_inverse_depth_per_m, 1.0);
  EXPECT_EQ(v.local.filter_options.sigma_inverse_depth_per_m, 1.0);
  EXPECT_FALSE(s.local.tracker.one_point_ransac);
  EXPECT_TRUE(v.local.tracker.one_point_ransac);
  EXPECT_EQ(s.local.tracker.map.grid_cols * 10 + s.local.tracker.map.grid_rows, 43);
  EXPECT_EQ(v.local.tracker.map.grid_cols * 10 + v.local.tracker.map.grid_rows, 64);
  const SubmapBuilderOptions library;
  EXPECT_EQ(s.local.max_features, library.max_features);
  EXPECT_EQ(v.local.max_features, library.max_features);
  // A file's key wins over either input's default.
  const std::string path = write("noise.yaml", "%YAML:1.0\nfilter:\n  sigma_pixel_px: 2.0\n");
  EXPECT_EQ(read_pipeline_config(path, InputKind::video).local.filter_options.sigma_pixel_px, 2.0);
  EXPECT_EQ(read_pipeline_config(path, InputKind::synthetic).local.filter_options.sigma_pixel_px, 2.0);
}

// Every key of the flat files is refused with one message naming the key that replaced it.
TEST_F(RunConfig, FlatKeysNameTheirNewKeys) {
  const std::vector<std::pair<std::string, std::string>> moved = {
      {"filter", "filter.name"},
      {"sigma_scheme", "filter.sigma_scheme"},
      {"sigma_pixel_px", "filter.sigma_pixel_px"},
      {"sigma_acc_mps2", "filter.sigma_acc_mps2"},
      {"sigma_alpha_radps2", "filter.sigma_alpha_radps2"},
      {"initial_inverse_depth_per_m", "filter.initial_inverse_depth_per_m"},
      {"sigma_inverse_depth_per_m", "filter.sigma_inverse_depth_per_m"},
      {"submap_max_features", "submap.max_features"},
      {"lost_after_untracked_frames", "submap.lost_after_untracked_frames"},
      {"submap_handoff_closing_frame_features", "submap.handoff_closing_frame_features"},
      {"submap_subtract_inverse_depth_prior", "submap.subtract_inverse_depth_prior"},
      {"start_sigma_vel_mps", "submap.start_sigma_vel_mps"},
      {"start_sigma_angvel_radps", "submap.start_sigma_angvel_radps"},
      {"gate_probability", "tracker.gate_probability"},
      {"min_matched_for_tracked", "tracker.min_matched_for_tracked"},
      {"ransac_inlier_threshold_px", "tracker.ransac_inlier_threshold_px"},
      {"min_visible_features", "features.min_visible"},
      {"max_visible_features", "features.max_visible"},
      {"max_new_features_per_frame", "features.max_new_per_frame"},
      {"min_attempts_before_delete", "features.min_attempts_before_delete"},
      {"min_match_ratio", "features.min_match_ratio"},
      {"linearity_threshold", "features.linearity_threshold"},
      {"recall_max_visible_features", "frontend.recall_max_visible_features"},
      {"recall_max_new_features_per_frame", "frontend.recall_max_new_per_frame"},
      {"video_recall", "frontend.recall"},
      {"video_recall_max_hamming", "frontend.recall_max_hamming_bits"},
      {"video_max_measured_features", "frontend.max_measured_features"},
      {"video_min_ncc", "frontend.min_ncc"},
      {"video_max_search_radius_px", "frontend.max_search_radius_px"},
      {"loop_skip_recent_submaps", "loops.skip_recent_submaps"},
      {"loop_min_shared_features", "loops.min_shared_features"},
      {"loop_max_candidates_per_submap", "loops.max_candidates_per_submap"},
      {"loop_appearance", "loops.appearance"},
      {"loop_appearance_skip_recent_submaps", "loops.appearance_skip_recent_submaps"},
      {"loop_appearance_min_matches", "loops.appearance_min_matches"},
      {"loop_appearance_max_hamming", "loops.appearance_max_hamming_bits"},
      {"loop_chi2_probability", "loops.chi2_probability"},
      {"odometry_log_scale_sigma", "odometry.log_scale_sigma"},
      {"odometry_from_filter_end_pose", "odometry.from_filter_end_pose"},
      {"joining_max_iterations", "joining.max_iterations"},
      {"joining_handoff_log_scale_sigma", "joining.handoff_log_scale_sigma"},
      {"outputs_from_joining", "output.from_joining"},
  };
  const std::string printed = pipeline_config_yaml(read_pipeline_config(""), "test");
  for (const auto& [old_key, new_key] : moved) {
    SCOPED_TRACE(old_key);
    const std::string path = write("flat.yaml", "%YAML:1.0\n" + old_key + ": 1\n");
    EXPECT_EQ(input_error_of([&] { read_pipeline_config(path); }),
              path + ": key '" + old_key + "' is now '" + new_key + "'");
    // The new key is a setting of the printed file.
    const size_t dot = new_key.find('.');
    EXPECT_NE(printed.find("\n" + new_key.substr(0, dot) + ":\n"), std::string::npos);
    EXPECT_NE(printed.find("\n  " + new_key.substr(dot + 1) + ": "), std::string::npos);
  }
  for (const char* hook : {"fault_update_failure_every", "fault_nan_observation_fraction"}) {
    const std::string path = write("hook.yaml", std::string("%YAML:1.0\n") + hook + ": 1\n");
    const std::string e = input_error_of([&] { read_pipeline_config(path); });
    EXPECT_EQ(e.rfind(path + ": key '" + hook + "' is a test hook, not a setting", 0), 0u) << e;
  }
}

// Every printed setting has a comment of its own; the test hooks are not among them.
TEST_F(RunConfig, PrintedFileCommentsEveryKeyAndHasNoTestHook) {
  const std::string text = pipeline_config_yaml(video_pipeline_defaults(), "test");
  std::istringstream lines(text);
  std::string line, previous;
  int keys = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("  ", 0) == 0 && line.rfind("  #", 0) != 0) {
      ++keys;
      EXPECT_EQ(previous.rfind("  # ", 0), 0u) << line;
      EXPECT_GT(previous.size(), 10u) << line;
    }
    previous = line;
  }
  EXPECT_EQ(keys, 50);
  for (const char* hook : {"fault_", "faults", "inject", "failure", "nan_"}) EXPECT_EQ(text.find(hook), std::string::npos) << hook;
}

TEST_F(RunConfig, BadValueNamesFileAndKey) {
  const std::string path = write("bad.yaml", "%YAML:1.0\nfilter:\n  name: kalman\n");
  EXPECT_EQ(input_error_of([&] { read_pipeline_config(path); }),
            path + ": key 'filter.name': unknown filter 'kalman'");
  const std::string flag = write("flag.yaml", "%YAML:1.0\nloops:\n  appearance: 2\n");
  EXPECT_EQ(input_error_of([&] { read_pipeline_config(flag); }),
            flag + ": key 'loops.appearance': not a boolean (true/false/0/1)");
}

}  // namespace
}  // namespace srslam
