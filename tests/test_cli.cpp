// The srslam executable as a user meets it: every bad input ends the process normally with a
// non-zero code and exactly one line on stderr that names the file, key or option at fault.
#include <algorithm>
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/process_support.hpp"
#include "tests/support/test_support.hpp"
#include <nlohmann/json.hpp>

namespace srslam {
namespace {

namespace fs = std::filesystem;

struct RunResult {
  bool exited = false;  // false: killed by a signal (or could not be started)
  int code = -1;
  std::string out, err;
};

// "one line": non-empty, ends in a newline and holds no other.
::testing::AssertionResult is_one_line(const std::string& text) {
  if (text.empty()) return ::testing::AssertionFailure() << "stderr is empty";
  if (text.back() != '\n' || text.find('\n') != text.size() - 1)
    return ::testing::AssertionFailure() << "stderr is not exactly one line:\n" << text;
  if (text.rfind("srslam: error: ", 0) != 0)
    return ::testing::AssertionFailure() << "stderr does not start with 'srslam: error: ': " << text;
  return ::testing::AssertionSuccess();
}

class Cli : public TempDirTest {
 protected:

  // Runs SRSLAM_BINARY with exactly these arguments (no shell), stdout and stderr to files.
  RunResult run(const std::vector<std::string>& args) {
    const int n = ++runs_;
    const std::string out_path = (dir_ / ("stdout_" + std::to_string(n))).string();
    const std::string err_path = (dir_ / ("stderr_" + std::to_string(n))).string();
    RunResult r;
    const pid_t pid = spawn_process(SRSLAM_BINARY, args, out_path, err_path);
    EXPECT_GE(pid, 0) << "cannot start " << SRSLAM_BINARY;
    if (pid < 0) return r;
    const int status = wait_for_process(pid);
    EXPECT_NE(status, -1);
    if (status == -1) return r;
    r.exited = WIFEXITED(status);
    r.code = r.exited ? WEXITSTATUS(status) : -1;
    if (WIFSIGNALED(status)) ADD_FAILURE() << "srslam killed by signal " << WTERMSIG(status);
    r.out = file_bytes(out_path);
    r.err = file_bytes(err_path);
    return r;
  }

  // Checks the failure shape and that the message mentions every one of `names`.
  void expect_failure_naming(const std::vector<std::string>& args, const std::vector<std::string>& names) {
    std::string shown;
    for (const std::string& a : args) shown += " " + a;
    SCOPED_TRACE("srslam" + shown);
    const RunResult r = run(args);
    ASSERT_TRUE(r.exited);
    EXPECT_NE(r.code, 0);
    EXPECT_TRUE(is_one_line(r.err));
    for (const std::string& name : names) EXPECT_NE(r.err.find(name), std::string::npos) << "no '" << name << "' in: " << r.err;
  }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // A small valid dataset in DIR/name; returns its folder.
  std::string simulate(const std::string& name) {
    const std::string out = path(name);
    const RunResult r = run({"simulate", "--scenario", "tumble", "--frames", "60", "--seed", "5", "--out", out});
    EXPECT_TRUE(r.exited);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    return out;
  }

  int runs_ = 0;
};

TEST_F(Cli, HelpListsSubcommands) {
  const RunResult r = run({"--help"});
  ASSERT_TRUE(r.exited);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("simulate"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("eval"), std::string::npos) << r.out;
  EXPECT_EQ(r.err, "");
}

TEST_F(Cli, UnknownSubcommand) { expect_failure_naming({"bogus"}, {"'bogus'", "simulate", "eval"}); }

TEST_F(Cli, NoSubcommand) { expect_failure_naming({}, {"subcommand"}); }

TEST_F(Cli, SimulateUnknownOption) {
  expect_failure_naming({"simulate", "--bogus"}, {"--bogus"});
  expect_failure_naming({"simulate", "--scenario", "grid", "--out", path("d"), "--bogus"}, {"--bogus"});
  EXPECT_FALSE(fs::exists(path("d")));
}

TEST_F(Cli, SimulateBadNumber) {
  expect_failure_naming({"simulate", "--scenario", "grid", "--frames", "abc", "--out", path("d")}, {"--frames"});
}

// A count or rate outside its meaning is refused, naming the option, before anything is written.
TEST_F(Cli, RunRefusesCountsAndRatesOutsideTheirMeaning) {
  const std::string data = simulate("data");
  expect_failure_naming({"run", "--input", data, "--out", path("o1"), "--max-frames", "-5"}, {"--max-frames", "-5"});
  EXPECT_FALSE(fs::exists(path("o1")));
  for (const char* fps : {"0", "-2"})
    expect_failure_naming({"run", "--input", data, "--out", path("o2"), "--fps", fps}, {"--fps", fps});
  EXPECT_FALSE(fs::exists(path("o2")));
  expect_failure_naming({"nees", "--threads", "0", "--runs", "1", "--frames", "5"}, {"--threads"});
  expect_failure_naming({"refine", path("o3"), "--max-iterations", "0"}, {"--max-iterations"});
}

// A saved map is for --localise only, which takes the options of tracking a video and no others.
TEST_F(Cli, MapNeedsLocaliseAndLocaliseTakesItsOwnOptions) {
  const std::string data = simulate("data");
  expect_failure_naming({"run", "--map", data, "--input", data, "--out", path("o1")}, {"--map", "--localise"});
  expect_failure_naming({"run", "--map", data, "--localise", "--deterministic", "--input", data, "--out", path("o2")},
                        {"--localise takes"});
  // An observation dataset's run is no map to localise in.
  ASSERT_EQ(run({"run", "--input", data, "--out", path("run")}).code, 0);
  expect_failure_naming({"run", "--map", path("run"), "--localise", "--input", data, "--out", path("o3")},
                        {path("run"), "observation dataset"});
  EXPECT_FALSE(fs::exists(path("o1")));
}

TEST_F(Cli, UnknownScenarioListsKnownOnes) {
  expect_failure_naming({"simulate", "--scenario", "nosuch", "--out", path("d")},
                        {"'nosuch'", "grid", "tumble", "loop", "figure8"});
  EXPECT_FALSE(fs::exists(path("d")));
}

TEST_F(Cli, SimulateUnwritableOutput) {
  expect_failure_naming({"simulate", "--scenario", "grid", "--frames", "5", "--out", "/proc/forbidden/x"},
                        {"/proc/forbidden/x"});
}

TEST_F(Cli, EvalMissingGroundTruth) {
  const std::string d = simulate("d");
  const std::string missing = path("no_such_gt.txt");
  expect_failure_naming({"eval", "--gt", missing, "--est", d + "/groundtruth.txt"}, {missing});
}

TEST_F(Cli, EvalMalformedEstimate) {
  const std::string est = path("est.txt");
  std::ofstream(est) << "# estimate\n"
                        "0.0 0 0 0 0 0 0 1\n"
                        "0.1 1 0 0 0 0 0\n"  // 7 fields
                        "0.2 2 0 0 0 0 0 1\n";
  const std::string d = simulate("d");
  expect_failure_naming({"eval", "--gt", d + "/groundtruth.txt", "--est", est}, {est + ":3"});
}

TEST_F(Cli, EvalUnknownAlignment) {
  const std::string d = simulate("d");
  const std::string gt = d + "/groundtruth.txt";
  expect_failure_naming({"eval", "--gt", gt, "--est", gt, "--align", "affine"}, {"--align", "'affine'"});
}

TEST_F(Cli, EvalNoSharedTimestamps) {
  const std::string d = simulate("d");
  const std::string est = path("shifted.txt");
  {
    std::ofstream out(est);
    for (int i = 0; i < 20; ++i) out << 1000.0 + i << " " << i << " 0 0 0 0 0 1\n";
  }
  expect_failure_naming({"eval", "--gt", d + "/groundtruth.txt", "--est", est}, {"timestamp"});
}

TEST_F(Cli, RunMissingInput) {
  const std::string missing = path("no_such_dataset");
  expect_failure_naming({"run", "--input", missing, "--out", path("out")}, {missing});
}

// An unknown key, and a key of the flat files (named with the key that replaced it).
TEST_F(Cli, RunConfigWithUnknownOrFlatKey) {
  const std::string d = simulate("d");
  const std::string cfg = path("bad.yaml");
  for (const auto& [text, message] :
       std::vector<std::pair<std::string, std::string>>{{"submap:\n  max_featurez: 40\n", "unknown key 'submap.max_featurez'"},
                                                        {"submap_max_features: 40\n", "key 'submap_max_features' is now 'submap.max_features'"}}) {
    std::ofstream(cfg) << "%YAML:1.0\n---\n" << text;
    expect_failure_naming({"run", "--input", d, "--out", path("out"), "--config", cfg}, {cfg + ": " + message});
  }
}

TEST_F(Cli, RunConfigWithBadValue) {
  const std::string d = simulate("d");
  const std::string cfg = path("bad.yaml");
  std::ofstream(cfg) << "%YAML:1.0\n---\nfilter:\n  name: kalman\n";
  expect_failure_naming({"run", "--input", d, "--out", path("out"), "--config", cfg}, {cfg, "filter.name", "kalman"});
}

// The printed config works unchanged as a config: a run with it writes the same bytes as a run
// without one, and printed again over it, it is the same file (the header's last line aside).
TEST_F(Cli, PrintedConfigGivesTheSameRun) {
  const std::string d = simulate("d");
  const RunResult printed = run({"run", "--print-config", "--input", d});
  ASSERT_EQ(printed.code, 0) << printed.err;
  const std::string cfg = path("printed.yaml");
  std::ofstream(cfg) << printed.out;
  const RunResult again = run({"run", "--print-config", "--input", d, "--config", cfg});
  ASSERT_EQ(again.code, 0) << again.err;
  const auto without_about = [](const std::string& text) {
    std::istringstream in(text);
    std::string line, out;
    while (std::getline(in, line))
      if (line.rfind("# The defaults of", 0) != 0) out += line + "\n";
    return out;
  };
  EXPECT_NE(again.out.find("with the settings of " + cfg), std::string::npos);
  EXPECT_EQ(without_about(again.out), without_about(printed.out));

  const RunResult plain = run({"run", "--input", d, "--out", path("plain"), "--deterministic"});
  ASSERT_EQ(plain.code, 0) << plain.err;
  const RunResult configured = run({"run", "--input", d, "--out", path("configured"), "--deterministic", "--config", cfg});
  ASSERT_EQ(configured.code, 0) << configured.err;
  int compared = 0;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(path("plain"))) {
    const std::string name = fs::relative(e.path(), path("plain")).string();
    // The estimates (the rest holds timings and paths).
    const bool estimate = name == "map.ply" || name.rfind("submaps/", 0) == 0 ||
                          (name.rfind("trajectory", 0) == 0 && fs::path(name).extension() == ".txt");
    if (!e.is_regular_file() || !estimate) continue;
    EXPECT_EQ(file_bytes(e.path()), file_bytes(fs::path(path("configured")) / name)) << name;
    ++compared;
  }
  EXPECT_GE(compared, 4);
}

// Without --input the synthetic defaults are printed, and the header says so; an image input's
// differ where the table says (pixel noise here); a missing input is named.
TEST_F(Cli, PrintConfigSaysWhichDefaults) {
  const RunResult synthetic = run({"run", "--print-config"});
  ASSERT_EQ(synthetic.code, 0) << synthetic.err;
  EXPECT_EQ(synthetic.out.rfind("%YAML:1.0\n", 0), 0u);
  EXPECT_NE(synthetic.out.find("The defaults of a synthetic observation dataset (no --input given"), std::string::npos);
  EXPECT_NE(synthetic.out.find("\n  sigma_pixel_px: 0.5\n"), std::string::npos);
  const std::string images = path("images");
  fs::create_directories(images);
  const RunResult video = run({"run", "--print-config", "--input", images});
  ASSERT_EQ(video.code, 0) << video.err;
  EXPECT_NE(video.out.find("The defaults of an image input (--input " + images + ")"), std::string::npos);
  EXPECT_NE(video.out.find("\n  sigma_pixel_px: 1.0\n"), std::string::npos);
  EXPECT_NE(video.out.find("\n  one_point_ransac: true\n"), std::string::npos);
  const std::string missing = path("absent");
  expect_failure_naming({"run", "--print-config", "--input", missing}, {missing});
}

// The fault hooks are options of `srslam run` that neither --help nor --print-config shows.
TEST_F(Cli, FaultHooksAreHiddenOptions) {
  const RunResult help = run({"run", "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("--inject-frame-fault"), std::string::npos);
  EXPECT_EQ(help.out.find("--inject-update-failure-every"), std::string::npos);
  EXPECT_EQ(help.out.find("--inject-nan-observations"), std::string::npos);
  const std::string d = simulate("d");
  const RunResult r = run({"run", "--input", d, "--out", path("out"), "--deterministic", "--inject-update-failure-every",
                           "7", "--inject-nan-observations", "0.05"});
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json s = nlohmann::json::parse(file_bytes(path("out") + "/summary.json"));
  EXPECT_EQ(s["faults_injected"]["update_failure_every"].get<long>(), 7);
  EXPECT_GT(s["faults_injected"]["nan_observations"].get<long>(), 0);
  EXPECT_GT(s["numerical_recoveries"].get<long>(), 0);
}

TEST_F(Cli, RunWritesEveryOutputAndACompleteSummary) {
  const std::string d = simulate("d");
  const RunResult r = run({"run", "--input", d, "--out", path("out"), "--deterministic"});
  ASSERT_TRUE(r.exited);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");  // no progress bar when stderr is not a terminal
  for (const char* f : {"trajectory.txt", "trajectory_open_loop.txt", "map.ply", "summary.json", "trajectory_top.png",
                        "frame_time.png", "submaps/submap_000000.bin"})
    EXPECT_TRUE(std::filesystem::exists(path("out") + "/" + f)) << f;
  EXPECT_NE(file_bytes(path("out") + "/summary.json").find("\"completed\": true"), std::string::npos);
}

TEST_F(Cli, SimulateThenEvalAgainstItself) {
  const std::string d = simulate("d");
  for (const char* file : {"calib.yaml", "groundtruth.txt", "observations.txt", "landmarks.txt"})
    EXPECT_TRUE(fs::exists(d + "/" + file)) << file;
  const std::string json_path = path("metrics.json");
  const RunResult r =
      run({"eval", "--gt", d + "/groundtruth.txt", "--est", d + "/groundtruth.txt", "--json", json_path});
  ASSERT_TRUE(r.exited);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  nlohmann::json j;
  ASSERT_NO_THROW(j = nlohmann::json::parse(file_bytes(json_path))) << file_bytes(json_path);
  for (const char* key : {"ate_rmse", "ate_mean", "ate_median", "ate_max", "ate_percent_of_path", "path_length",
                          "scale", "rpe_trans_rmse", "rpe_rot_deg_rmse", "matched_poses"}) {
    ASSERT_TRUE(j.contains(key)) << key << " missing from " << j.dump();
    EXPECT_TRUE(j[key].is_number()) << key << " in " << j.dump();
  }
  EXPECT_LE(j["ate_rmse"].get<double>(), 1e-9);
  EXPECT_NEAR(j["scale"].get<double>(), 1.0, 1e-9);
  EXPECT_EQ(j["matched_poses"].get<long>(), 60);
  EXPECT_GT(j["path_length"].get<double>(), 0.0);
}

TEST_F(Cli, SimulateIsDeterministic) {
  const std::string a = simulate("a");
  const std::string b = simulate("b");
  std::vector<std::string> names_a, names_b;
  for (const auto& entry : fs::directory_iterator(a)) names_a.push_back(entry.path().filename().string());
  for (const auto& entry : fs::directory_iterator(b)) names_b.push_back(entry.path().filename().string());
  std::sort(names_a.begin(), names_a.end());
  std::sort(names_b.begin(), names_b.end());
  ASSERT_EQ(names_a, names_b);
  ASSERT_GE(names_a.size(), 4u);
  for (const std::string& name : names_a) {
    const std::string content = file_bytes(a + "/" + name);
    EXPECT_FALSE(content.empty()) << name;
    EXPECT_TRUE(content == file_bytes(b + "/" + name)) << name << " differs between two runs with the same seed";
  }
}

}  // namespace
}  // namespace srslam
