// Soak: a 100 000-frame synthetic loop (about 3.3 km, 65 laps) through `srslam run
// --deterministic` as a user runs it, without the joining problem. Asserted: the run completes on every frame, the state
// stays within the submap bound, and the peak resident set stays within what the dataset held
// in memory explains (the local and global layers add only per-submap records). Reported, not
// asserted: the per-frame times (first and last decile) and the throughput.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "local/submap/submap_builder.hpp"
#include "tests/support/process_support.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

class Soak : public TempDirTest {
 protected:
  // Runs srslam with `args`; returns its peak RSS in MB (−1 if it did not exit with 0).
  double run_srslam(const std::vector<std::string>& args, const std::string& log) {
    const std::string out = (dir_ / (log + ".out")).string(), err = (dir_ / (log + ".err")).string();
    const pid_t pid = spawn_process(SRSLAM_BINARY, args, out, err);
    if (pid < 0) return -1;
    struct rusage usage{};
    const int status = wait_for_process(pid, &usage);
    if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      std::ifstream e(err);
      ADD_FAILURE() << "srslam " << args.front() << " failed: " << e.rdbuf();
      return -1;
    }
    return static_cast<double>(usage.ru_maxrss) / 1024.0;
  }
};

TEST_F(Soak, HundredThousandFramesWithBoundedStateAndMemory) {
  const long frames = 100000;
  const std::string data = (dir_ / "data").string(), out = (dir_ / "out").string();
  ASSERT_GT(run_srslam({"simulate", "--scenario", "loop", "--frames", std::to_string(frames), "--seed", "11",
                        "--out", data}, "simulate"), 0);
  const double observations_mb = static_cast<double>(std::filesystem::file_size(data + "/observations.txt")) / 1e6;
  // Without the joining problem: its cost grows with the whole map (docs/results.md, "The global layer"),
  // so it is measured on its own; the soak is about the local layer and the pose graph.
  const std::string config = write_text("soak.yaml", "%YAML:1.0\njoining:\n  max_iterations: 0\n");
  const double rss_mb = run_srslam({"run", "--input", data, "--out", out, "--deterministic", "--config", config}, "run");
  ASSERT_GT(rss_mb, 0);
  std::ifstream in(out + "/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_TRUE(s["completed"].get<bool>());
  EXPECT_EQ(s["frames"].get<long>(), frames);
  EXPECT_GE(s["frames_tracked"].get<long>(), frames - 10);
  // The bound: the submap closes at max_features entries; a frame may add up to
  // max_new_per_frame more before the check, and an inverse-depth entry has 6 states.
  const SubmapBuilderOptions defaults;
  const long bound = 12 + 6 * (defaults.max_features + defaults.tracker.map.max_new_per_frame);
  EXPECT_LE(s["max_state_size"].get<long>(), bound);
  // The dataset is read whole (frames, ground truth, ~5 M observations); 120 bytes per line of
  // observations.txt covers it and its index, and 300 MB the rest (the submaps' records, the
  // global layer, libraries). Measured: see the printout and docs/results.md.
  const double rss_bound_mb = 300 + 3.0 * observations_mb;
  EXPECT_LT(rss_mb, rss_bound_mb);
  std::printf("soak: %ld frames, %ld submaps, max state %ld (bound %ld), peak RSS %.0f MB (bound %.0f MB; "
              "observations.txt %.0f MB), frame ms p50 first decile %.3f, last decile %.3f, %.0f frames/s, "
              "ATE %.3f m (%.3f %% of the path)\n",
              frames, s["submaps"].get<long>(), s["max_state_size"].get<long>(), bound, rss_mb, rss_bound_mb,
              observations_mb, s["frame_ms_first_decile_p50"].get<double>(), s["frame_ms_last_decile_p50"].get<double>(),
              s["fps"].get<double>(), s["ate"]["ate_rmse"].get<double>(), s["ate"]["ate_percent_of_path"].get<double>());
}

}  // namespace
}  // namespace srslam
