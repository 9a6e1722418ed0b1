#pragma once
// What `srslam run --resume OUT` needs to finish an interrupted run: the run's own options,
// written to OUT/run.json (and its config file copied to OUT/run_config.yaml) before the first
// frame, and the submaps it closed, read back from OUT/submaps. The global layer's state is a
// function of those files, so replaying them rebuilds it.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "apps/pipeline/run_pipeline.hpp"
#include "common/camera.hpp"
#include "common/submap.hpp"

namespace srslam {

// What identifies the input a run started from, so that a resume can refuse another one: the
// input's bytes, file count and latest modification time (a folder: every file under it), and
// the calibration the run used.
nlohmann::json input_fingerprint(const std::string& input, const CameraIntrinsics& calibration);

// Writes OUT/run.json (atomically, with the fingerprint) and, when the run has a config file,
// its copy.
void write_run_manifest(const RunOptions& options, const nlohmann::json& fingerprint);

// Throws InputError naming what changed when OUT/run.json's fingerprint is not `now` (a run
// whose manifest has none is not checked).
void check_resumed_input(const std::string& out, const nlohmann::json& now);

// The options of the run that wrote OUT/run.json, with out_dir = out and config_path pointing
// at the copy. Throws InputError naming the file and the key when it is missing or damaged.
RunOptions read_run_manifest(const std::string& out);

// Every submap in `submap_dir`, in id order, checked to form one run: ids 0, 1, … and frames
// that follow on. Throws InputError naming the file when one is unreadable or does not fit.
std::vector<Submap> read_closed_submaps(const std::string& submap_dir);

}  // namespace srslam
