// `srslam bench` writes every key the README lists, and its identity figures (SRUKF against
// UKF over the run) are at the level of rounding. Timings are reported, never asserted.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "apps/commands/commands.hpp"

namespace srslam {
namespace {

TEST(BenchCommand, WritesEveryKeyAndTheFiltersAgree) {
  const std::string dir = std::filesystem::temp_directory_path() / ("srslam_bench_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  BenchCommandOptions o;
  o.sizes = {60, 100, 210};
  o.frames = 6;
  o.as_tracker = true;
  o.json_path = dir + "/b.json";
  o.plot_path = dir + "/b.png";
  ASSERT_EQ(run_bench(o), 0);
  std::ifstream in(o.json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j["sizes"], (std::vector<long>{60, 99, 210}));
  for (const char* f : {"ekf", "ukf", "srukf_dense", "srukf"}) {
    for (const char* k : {"predict_ms", "innovation_ms", "update_ms", "total_ms", "gflops", "floor_ms", "over_floor"}) {
      ASSERT_TRUE(j["filters"][f].contains(k)) << f << "." << k;
      EXPECT_EQ(j["filters"][f][k].size(), 3u);
      for (double v : j["filters"][f][k]) EXPECT_GT(v, 0.0) << f << "." << k;
    }
    EXPECT_TRUE(j["slope"].contains(f));
  }
  EXPECT_EQ(j["ratio_srukf_ekf"].size(), 3u);
  // The tracker's frame holds the kernels' and more (every entry predicted, the hypotheses).
  ASSERT_EQ(j["ratio_srukf_ekf_as_tracker"].size(), 3u);
  for (const char* f : {"ekf", "srukf"}) {
    ASSERT_EQ(j["filters"][f]["as_tracker_ms"].size(), 3u) << f;
    EXPECT_GT(j["filters"][f]["as_tracker_ms"][2].get<double>(), 0.0) << f;
    EXPECT_GE(j["filters"][f]["as_tracker_hypotheses"][2].get<double>(), 1.0) << f;
  }
  ASSERT_EQ(j["gemm_gflops"].size(), 3u);  // one GEMM rate per size, with the filters' threads
  for (double g : j["gemm_gflops"]) EXPECT_GT(g, 0.0);
  EXPECT_GE(j["threads"].get<int>(), 1);
  // Each floor is the nominal flops at that size's GEMM rate.
  EXPECT_NEAR(j["filters"]["ekf"]["over_floor"][2].get<double>() * j["filters"]["ekf"]["floor_ms"][2].get<double>(),
              j["filters"]["ekf"]["total_ms"][2].get<double>(), 1e-9);
  EXPECT_LE(j["identity"]["max_rel_diff_mean"].get<double>(), 1e-9);
  EXPECT_LE(j["identity"]["max_rel_diff_cov"].get<double>(), 1e-9);
  EXPECT_GT(std::filesystem::file_size(o.plot_path), 1000u);
  std::filesystem::remove_all(dir);
}

TEST(BenchCommand, RejectsBadSizes) {
  BenchCommandOptions o;
  o.sizes = {5};
  EXPECT_THROW(run_bench(o), std::exception);
}

}  // namespace
}  // namespace srslam
