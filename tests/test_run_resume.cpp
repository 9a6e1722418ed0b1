// Crash safety of `srslam run`: the run is killed with SIGKILL at several points; every submap
// file it left is readable (checksum), none is changed by the resumed run, and
// `srslam run --resume OUT` finishes with a trajectory.txt byte-identical to that of a run that
// was never interrupted (--deterministic).
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <thread>

#include "common/submap_io.hpp"
#include "datasets/dataset.hpp"
#include "datasets/synthetic_world.hpp"
#include "tests/support/process_support.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

size_t submap_count(const fs::path& out) {
  std::error_code ec;
  if (!fs::is_directory(out / "submaps", ec)) return 0;
  return list_submap_files((out / "submaps").string()).size();
}

class RunResume : public TempDirTest {
 protected:
  // Runs srslam to the end; returns its exit status as waitpid gives it.
  int run_to_end(const std::vector<std::string>& args, const std::string& log) {
    const pid_t pid = spawn_process(SRSLAM_BINARY, args, path(log + ".out"), path(log + ".err"));
    return pid < 0 ? -1 : wait_for_process(pid);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
};

TEST_F(RunResume, KilledRunsResumeToTheSameTrajectory) {
  SyntheticOptions so;
  so.frames = 1500;
  so.seed = 3;
  write_dataset(path("data"), simulate_scenario("loop", so));
  ASSERT_EQ(run_to_end({"run", "--input", path("data"), "--out", path("whole"), "--deterministic"}, "whole"), 0)
      << file_bytes(path("whole.err"));
  const std::string expected = file_bytes(path("whole/trajectory.txt"));
  const size_t submaps = submap_count(path("whole"));
  ASSERT_GE(submaps, 4u);

  // Kill points: once run.json exists but no submap does, then after a seeded random number of
  // submaps and a seeded random delay (the process may be anywhere: in a frame, in a write, in
  // the global layer).
  std::mt19937 rng(20261216);
  std::vector<size_t> after_submaps = {0};
  for (int k = 0; k < 3; ++k) after_submaps.push_back(1 + rng() % (submaps - 1));
  int killed_mid_run = 0;
  for (size_t i = 0; i < after_submaps.size(); ++i) {
    const std::string out = path("killed" + std::to_string(i));
    SCOPED_TRACE(out + ", killed after " + std::to_string(after_submaps[i]) + " submaps");
    const pid_t pid = spawn_process(SRSLAM_BINARY, {"run", "--input", path("data"), "--out", out, "--deterministic"},
                                    out + ".out", out + ".err");
    ASSERT_GE(pid, 0);
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    const auto ready = [&] {
      return after_submaps[i] == 0 ? fs::exists(out + "/run.json") : submap_count(out) >= after_submaps[i];
    };
    while (!ready() && std::chrono::steady_clock::now() < give_up && waitpid(pid, nullptr, WNOHANG) == 0)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    std::this_thread::sleep_for(std::chrono::milliseconds(rng() % 30));
    const bool was_running = kill(pid, SIGKILL) == 0;
    const int status = wait_for_process(pid);
    if (was_running && WIFSIGNALED(status)) ++killed_mid_run;

    // What the killed run left: every submap file reads back (magic, length, checksum).
    std::map<std::string, std::string> left;
    if (fs::is_directory(out + "/submaps"))
      for (const std::string& f : list_submap_files(out + "/submaps")) {
        EXPECT_NO_THROW(read_submap(f)) << f;
        left[f] = file_bytes(f);
      }
    if (!fs::exists(out + "/run.json")) continue;  // it died before writing anything: nothing to resume
    // Killed before the last submap closed, so nothing may claim the run complete.
    if (WIFSIGNALED(status) && fs::exists(out + "/summary.json"))
      EXPECT_EQ(file_bytes(out + "/summary.json").find("\"completed\": true"), std::string::npos);

    ASSERT_EQ(run_to_end({"run", "--resume", out}, "resume" + std::to_string(i)), 0)
        << file_bytes(path("resume" + std::to_string(i) + ".err"));
    EXPECT_TRUE(file_bytes(out + "/trajectory.txt") == expected) << "the resumed trajectory differs";
    EXPECT_EQ(submap_count(out), submaps);
    for (const auto& [f, bytes] : left) EXPECT_TRUE(file_bytes(f) == bytes) << f << " was changed by the resume";
    EXPECT_NE(file_bytes(out + "/summary.json").find("\"completed\": true"), std::string::npos);
  }
  // The kills must have hit running processes, or the test proved nothing.
  EXPECT_GE(killed_mid_run, 3);
}

TEST_F(RunResume, ResumeNeedsARunFolder) {
  fs::create_directories(path("empty"));
  ASSERT_NE(run_to_end({"run", "--resume", path("empty")}, "empty"), 0);
  const std::string err = file_bytes(path("empty.err"));
  EXPECT_NE(err.find(path("empty") + "/run.json"), std::string::npos) << err;
  ASSERT_NE(run_to_end({"run", "--resume", path("empty"), "--input", path("x")}, "both"), 0);
  EXPECT_NE(file_bytes(path("both.err")).find("--resume"), std::string::npos);
}

}  // namespace
}  // namespace srslam
