// scripts/batch (docs/batch.md): many `srslam run`s through GNU parallel, resumed the way each
// one needs, and the report. Four synthetic sequences, one with a broken calibration: three
// complete and the fourth is reported with srslam's own one-line error; fixed, `--resume` runs
// that one alone. A run killed mid-way is resumed from its submaps, not restarted. The Slurm
// script is run task by task as sbatch would run it (SLURM_ARRAY_TASK_ID), which needs no
// cluster (docs/batch.md says why no Slurm cluster is started here).
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "common/submap_io.hpp"
#include "datasets/dataset.hpp"
#include "datasets/synthetic_world.hpp"
#include "tests/support/process_support.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

namespace fs = std::filesystem;

const std::string kBatch = std::string(SRSLAM_SOURCE_DIR) + "/scripts/batch";

class Batch : public TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    setenv("SRSLAM_BIN", SRSLAM_BINARY, 1);
    if (std::system("command -v parallel >/dev/null 2>&1") != 0) GTEST_SKIP() << "GNU parallel is not installed (scripts/setup installs it)";
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  int run(const std::vector<std::string>& args, const std::string& log) {
    const pid_t pid = spawn_process("/bin/bash", args, path(log + ".out"), path(log + ".err"));
    const int status = pid < 0 ? -1 : wait_for_process(pid);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string simulate(const std::string& name, const std::string& scenario, long frames, std::uint64_t seed) {
    SyntheticOptions so;
    so.frames = frames;
    so.seed = seed;
    write_dataset(path(name), simulate_scenario(scenario, so));
    return path(name);
  }
  nlohmann::json report(const std::string& out) {
    std::ifstream in(out + "/report.json");
    return nlohmann::json::parse(in);
  }
};

long joblog_lines(const std::string& out) {
  std::ifstream in(out + "/joblog");
  long n = 0;
  for (std::string l; std::getline(in, l);) n += !l.empty() && l.rfind("Seq", 0) != 0;
  return n;
}

TEST_F(Batch, AFailedRunIsReportedAndResumedAlone) {
  const std::string d1 = simulate("d1", "loop", 300, 1), d2 = simulate("d2", "loop", 300, 2),
                    d3 = simulate("d3", "loop", 300, 3), d4 = simulate("d4", "tumble", 200, 4);
  const std::string good = file_bytes(d4 + "/calib.yaml");
  std::string broken = good;
  broken.replace(broken.find("Camera.fx:"), std::string("Camera.fx:").size(), "Camera.fx: -5.0\n# was:");
  std::ofstream(d4 + "/calib.yaml", std::ios::trunc) << broken;
  const std::string manifest = path("manifest.txt");
  std::ofstream(manifest) << "# three seeds of a loop and a tumble\n"
                          << "loop_seed1 " << d1 << " --deterministic\n"
                          << "loop_seed2 " << d2 << " --deterministic\n\n"
                          << "loop_seed3 " << d3 << "   # threaded\n"
                          << "tumble " << d4 << " --deterministic\n";
  const std::string out = path("out");
  EXPECT_NE(run({kBatch, manifest, out, "--jobs", "2"}, "first"), 0);
  nlohmann::json r = report(out);
  ASSERT_EQ(r["runs"].size(), 4u);
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(r["runs"][k]["completed"].get<bool>()) << r["runs"][k].dump();
  EXPECT_FALSE(r["runs"][3]["completed"].get<bool>());
  const std::string error = r["runs"][3]["error"].get<std::string>();
  EXPECT_EQ(error.rfind("srslam: error: " + d4 + "/calib.yaml", 0), 0u) << error;
  EXPECT_NE(error.find("Camera.fx"), std::string::npos) << error;
  EXPECT_NE(file_bytes(path("first.err")).find("tumble"), std::string::npos);
  ASSERT_EQ(r["seed_groups"].size(), 1u);
  EXPECT_EQ(r["seed_groups"][0]["completed"].get<long>(), 3);
  EXPECT_GT(r["seed_groups"][0]["ate_percent_mean"].get<double>(), 0.0);
  EXPECT_NE(file_bytes(out + "/report.md").find("| tumble | no |"), std::string::npos);
  EXPECT_TRUE(fs::exists(out + "/report.png"));
  EXPECT_EQ(joblog_lines(out), 4);

  const std::string done = file_bytes(out + "/loop_seed1/summary.json");
  std::ofstream(d4 + "/calib.yaml", std::ios::trunc) << good;
  EXPECT_EQ(run({kBatch, manifest, out, "--resume"}, "resume"), 0) << file_bytes(path("resume.err"));
  r = report(out);
  for (const nlohmann::json& row : r["runs"]) EXPECT_TRUE(row["completed"].get<bool>()) << row.dump();
  EXPECT_EQ(joblog_lines(out), 5);  // the one rerun, appended
  EXPECT_EQ(file_bytes(out + "/loop_seed1/summary.json"), done);  // complete runs are not touched
}

// Kills the srslam process whose command line names `out`.
bool kill_run_of(const std::string& out) {
  for (const fs::directory_entry& p : fs::directory_iterator("/proc")) {
    const std::string cmd = file_bytes(p.path() / "cmdline");
    if (cmd.find(out) != std::string::npos && cmd.find("run") != std::string::npos &&
        cmd.find("batch") == std::string::npos && cmd.find("srslam") != std::string::npos)
      return kill(std::stoi(p.path().filename().string()), SIGKILL) == 0;
  }
  return false;
}

TEST_F(Batch, AKilledRunIsResumedNotRestarted) {
  const std::string data = simulate("long", "loop", 3000, 5);
  const std::string manifest = path("manifest.txt");
  std::ofstream(manifest) << "long " << data << " --deterministic\n";
  const std::string out = path("out");
  const pid_t pid = spawn_process("/bin/bash", {kBatch, manifest, out}, path("first.out"), path("first.err"));
  ASSERT_GE(pid, 0);
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  const auto submaps = [&] {
    std::error_code ec;
    return fs::is_directory(out + "/long/submaps", ec) ? list_submap_files(out + "/long/submaps").size() : size_t{0};
  };
  while (submaps() < 3 && std::chrono::steady_clock::now() < give_up) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_TRUE(kill_run_of(out + "/long")) << "no srslam run to kill";
  wait_for_process(pid);
  EXPECT_FALSE(report(out)["runs"][0]["completed"].get<bool>());
  EXPECT_EQ(run({kBatch, manifest, out, "--resume"}, "resume"), 0) << file_bytes(path("resume.err"));
  std::ifstream in(out + "/long/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_TRUE(s["completed"].get<bool>());
  EXPECT_GT(s["resumed_from_frame"].get<long>(), 0);
  EXPECT_NE(file_bytes(out + "/long.log").find("resuming"), std::string::npos);
}

// The Slurm array script: one task per manifest line, each the same --run-one as a parallel job,
// here run as sbatch would run it (SLURM_ARRAY_TASK_ID set), then --report.
TEST_F(Batch, TheSlurmScriptRunsEachLineAsATask) {
  const std::string d1 = simulate("d1", "loop", 200, 1), d2 = simulate("d2", "tumble", 150, 2);
  const std::string manifest = path("manifest.txt");
  std::ofstream(manifest) << "a " << d1 << " --deterministic\nb " << d2 << "\n";
  const std::string out = path("out");
  ASSERT_EQ(run({kBatch, "--slurm", manifest, out}, "write"), 0) << file_bytes(path("write.err"));
  const std::string script = file_bytes(out + "/batch.sbatch");
  EXPECT_NE(script.find("#SBATCH --array=1-2\n"), std::string::npos) << script;
  EXPECT_NE(script.find("#SBATCH --requeue"), std::string::npos) << script;
  EXPECT_NE(script.find(out + "/runs.tsv"), std::string::npos) << script;
  for (const char* task : {"1", "2"}) {
    setenv("SLURM_ARRAY_TASK_ID", task, 1);
    EXPECT_EQ(run({out + "/batch.sbatch"}, std::string("task") + task), 0) << file_bytes(path(std::string("task") + task + ".err"));
  }
  unsetenv("SLURM_ARRAY_TASK_ID");
  EXPECT_EQ(run({kBatch, "--report", out}, "report"), 0) << file_bytes(path("report.err"));
  const nlohmann::json r = report(out);
  ASSERT_EQ(r["runs"].size(), 2u);
  EXPECT_TRUE(r["runs"][0]["completed"].get<bool>() && r["runs"][1]["completed"].get<bool>());
}

TEST_F(Batch, ABadManifestLineIsNamed) {
  const std::string manifest = path("manifest.txt");
  std::ofstream(manifest) << "a /x\n# fine\nlonely\n";
  EXPECT_EQ(run({kBatch, manifest, path("out")}, "bad"), 2);
  EXPECT_NE(file_bytes(path("bad.err")).find(manifest + ":3: a run needs NAME and INPUT"), std::string::npos)
      << file_bytes(path("bad.err"));
  std::ofstream(manifest, std::ios::trunc) << "a /x\na /y\n";
  EXPECT_EQ(run({kBatch, manifest, path("out")}, "twice"), 2);
  EXPECT_NE(file_bytes(path("twice.err")).find(":2: NAME 'a' is already the run of line 1"), std::string::npos)
      << file_bytes(path("twice.err"));
}

}  // namespace
}  // namespace srslam
