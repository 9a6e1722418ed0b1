// `srslam run` end to end on synthetic loops, several shapes and seeds, 3 % gross outliers:
// every loop that should close does, no false loop is accepted (each accepted loop edge is
// checked against the ground-truth relative pose of its two bases), the ATE after loop closure
// is below the open-loop ATE and under 1 % of the path, and --deterministic runs write
// byte-identical trajectory, map and submaps.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "apps/pipeline/run_pipeline.hpp"
#include "common/submap_io.hpp"
#include "datasets/synthetic_world.hpp"
#include "tests/support/test_support.hpp"

namespace srslam {
namespace {

struct Case {
  std::string scenario;
  uint64_t seed;
  bool distortion;
};

class RunRegression : public TempDirTest, public ::testing::WithParamInterface<Case> {
 protected:
  // Simulates the case and runs it; returns the summary.
  nlohmann::json simulate_and_run(const std::string& name, bool deterministic = true) {
    const Case& c = GetParam();
    SyntheticOptions so;
    so.seed = c.seed;
    so.gross_outlier_fraction = 0.03;
    so.lens_distortion = c.distortion;
    data_ = simulate_scenario(c.scenario, so);
    const std::string in = (dir_ / "data").string();
    if (!std::filesystem::exists(in)) write_dataset(in, data_);
    RunOptions o;
    o.input_dir = in;
    o.out_dir = (dir_ / name).string();
    o.deterministic = deterministic;
    o.progress = false;
    EXPECT_EQ(run_slam(o), 0);
    return nlohmann::json::parse(file_bytes(dir_ / name / "summary.json"));
  }

  // The ground-truth pose of a submap's base: the camera at the frame before its first (the
  // last frame of the previous submap), or at its first frame for the first submap.
  SE3 true_base(const std::vector<Submap>& submaps, long id) const {
    const Submap& s = submaps[static_cast<size_t>(id)];
    const long f = s.previous_id < 0 ? s.first_frame : s.first_frame - 1;
    const StampedPose& g = data_.groundtruth[static_cast<size_t>(f)];
    return SE3(SO3(g.orientation.toRotationMatrix()), g.position);
  }

  Dataset data_;
};

TEST_P(RunRegression, ClosesTheLoopsAndBeatsOpenLoop) {
  const nlohmann::json s = simulate_and_run("out");
  ASSERT_TRUE(s["completed"].get<bool>());
  const double path = s["ate"]["path_length"].get<double>();
  const double ate = s["ate"]["ate_rmse"].get<double>(), open = s["ate_open_loop"]["ate_rmse"].get<double>();
  std::printf("%s seed %lu: %ld submaps, %ld loops, %ld candidates rejected, ATE %.3f m (%.3f %%), open loop %.3f m\n",
              GetParam().scenario.c_str(), static_cast<unsigned long>(GetParam().seed), s["submaps"].get<long>(),
              s["loops_closed"].get<long>(), s["loop_candidates_rejected"].get<long>(), ate, 100 * ate / path, open);
  EXPECT_EQ(s["frames_tracked"].get<long>() + 1, s["frames"].get<long>());  // all but the first
  // Two laps: every submap of the second lap revisits the first, so loops must close.
  EXPECT_GE(s["loops_closed"].get<long>(), 2);
  EXPECT_LT(ate, open);
  EXPECT_LT(ate, 0.01 * path);

  // No false loop: each accepted edge agrees with the truth of its bases (rotation within 10°,
  // translation direction within 20° where the bases are apart). Loops with the first submap
  // are the least accurate (measured 3–7°): its points were mapped while the filter's velocity
  // was still converging from rest; a false loop would be off by tens of degrees.
  std::vector<Submap> submaps;
  for (const std::string& f : list_submap_files((dir_ / "out" / "submaps").string())) submaps.push_back(read_submap(f));
  for (const auto& e : s["loop_edges"]) {
    const long a = e["old_submap"].get<long>(), b = e["new_submap"].get<long>();
    const SE3 rel = true_base(submaps, a).inverse() * true_base(submaps, b);
    const auto& r = e["rotation_log"];
    const Eigen::Vector3d phi(r[0].get<double>(), r[1].get<double>(), r[2].get<double>());
    const double rot_err = SO3(SO3::exp(phi).matrix().transpose() * rel.rotation().matrix()).log().norm();
    EXPECT_LT(rot_err, 10.0 * M_PI / 180) << "loop " << a << " → " << b;
    const auto& t = e["translation"];
    const Eigen::Vector3d tm(t[0].get<double>(), t[1].get<double>(), t[2].get<double>());
    if (rel.translation().norm() > 0.5 && tm.norm() > 1e-9) {
      const double c = tm.normalized().dot(rel.translation().normalized());
      EXPECT_GT(c, std::cos(20.0 * M_PI / 180)) << "loop " << a << " → " << b;
    }
  }
}

TEST_P(RunRegression, DeterministicRunsAreByteIdentical) {
  simulate_and_run("one");
  simulate_and_run("two");
  for (const char* f : {"trajectory.txt", "trajectory_open_loop.txt", "map.ply"})
    EXPECT_EQ(file_bytes(dir_ / "one" / f), file_bytes(dir_ / "two" / f)) << f;
  const auto a = list_submap_files((dir_ / "one" / "submaps").string());
  const auto b = list_submap_files((dir_ / "two" / "submaps").string());
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) EXPECT_EQ(file_bytes(a[k]), file_bytes(b[k])) << a[k];
}

INSTANTIATE_TEST_SUITE_P(Loops, RunRegression,
                         ::testing::Values(Case{"loop", 1, false}, Case{"loop", 7, true}, Case{"figure8", 2, false}),
                         [](const auto& info) {
                           return info.param.scenario + "_seed" + std::to_string(info.param.seed) +
                                  (info.param.distortion ? "_distorted" : "");
                         });

}  // namespace
}  // namespace srslam
