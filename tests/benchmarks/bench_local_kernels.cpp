// Google Benchmark of the local layer's kernels at the sizes of the paper's comparison, to
// see where a frame's time goes: `build/bin/bench_local_kernels`. Not a test: nothing here
// passes or fails.
#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>
#include <random>

#include "common/numeric_runtime.hpp"
#include "local/filter/feature_conversion.hpp"
#include "local/filter/feature_deletion.hpp"
#include "local/filter/feature_initialisation.hpp"
#include "local/sqrt/rank_m_downdate.hpp"
#include "local/sqrt/rank_one_update.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {
namespace {

// A well-conditioned upper factor and a downdate of rank M that keeps it positive definite.
struct DowndateCase {
  Eigen::MatrixXd S, A;
  DowndateCase(Eigen::Index n, Eigen::Index m) {
    std::mt19937 rng(3);
    std::normal_distribution<double> g(0.0, 1.0);
    Eigen::MatrixXd B(n + 20, n);
    for (Eigen::Index i = 0; i < B.rows(); ++i)
      for (Eigen::Index j = 0; j < n; ++j) B(i, j) = g(rng);
    S = qr_upper_factor(B);
    A.resize(n, m);
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index j = 0; j < m; ++j) A(i, j) = g(rng);
    A *= 0.5 / std::sqrt(static_cast<double>(n));  // ‖A‖ < 1: I − AAᵀ stays positive definite
  }
};

void BM_DowndateBlocked(benchmark::State& st) {
  const DowndateCase c(st.range(0), st.range(1));
  for (auto _ : st) {
    Eigen::MatrixXd S = c.S;
    benchmark::DoNotOptimize(downdate_rank_m_blocked(S, c.A).ok);
  }
  st.counters["GFLOP/s"] = benchmark::Counter(2.0 * st.range(0) * st.range(0) * st.range(1),
                                              benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
}

// The two forward passes side by side: args n, M, block rows, pass (0 rows, 1 blocks).
void BM_DowndateGenerators(benchmark::State& st) {
  const DowndateCase c(st.range(0), st.range(1));
  const auto generators = st.range(3) == 0 ? DowndateGenerators::kRowRotations : DowndateGenerators::kBlockGram;
  for (auto _ : st) {
    Eigen::MatrixXd S = c.S;
    benchmark::DoNotOptimize(downdate_rank_m_blocked(S, c.A, st.range(2), generators).ok);
  }
  st.SetLabel(st.range(3) == 0 ? "rows" : "block-gram");
}

void BM_DowndateSequential(benchmark::State& st) {
  const DowndateCase c(st.range(0), st.range(1));
  const Eigen::MatrixXd U = c.S.transpose() * c.A;
  for (auto _ : st) {
    Eigen::MatrixXd S = c.S;
    benchmark::DoNotOptimize(downdate_rank_m_sequential(S, U).ok);
  }
}

void BM_CopyFactor(benchmark::State& st) {  // the copy both downdate benchmarks include
  const DowndateCase c(st.range(0), st.range(1));
  for (auto _ : st) {
    Eigen::MatrixXd S = c.S;
    benchmark::DoNotOptimize(S.data());
  }
}

void BM_QrTallSkinny(benchmark::State& st) {  // the innovation factor: (2N + M) × M
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd B(2 * st.range(0) + st.range(1), st.range(1));
  for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = g(rng);
  for (auto _ : st) benchmark::DoNotOptimize(qr_upper_factor(B).data());
}

void BM_CholeskySemidefinite(benchmark::State& st) {  // the UKF's factorisation per step
  const DowndateCase c(st.range(0), 1);
  const Eigen::MatrixXd P = c.S.transpose() * c.S;
  Eigen::MatrixXd S;
  for (auto _ : st) benchmark::DoNotOptimize(cholesky_upper_semidefinite(P, &S).ok);
}

// The SRUKF's feature operations (docs/algorithm.md §5) on a map of XYZ points in front of a
// camera at the origin, state size ≈ n (12 + 3·points, as `srslam bench` rounds it), with a
// correlated upper factor. `inverse_depth` puts one inverse-depth entry first (0) or last (1)
// in the map, or none (−1).
struct FeatureScene {
  PinholeRadTanCamera camera{intrinsics()};
  FilterState state;
  Eigen::MatrixXd S;

  static CameraIntrinsics intrinsics() {
    CameraIntrinsics k;
    k.fx = k.fy = 500.0;
    k.cx = 319.5;
    k.cy = 239.5;
    k.k1 = -0.05;
    k.width = 640;
    k.height = 480;
    return k;
  }

  FeatureScene(Eigen::Index n, int inverse_depth) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> spread(-0.4, 0.4), depth(3.0, 8.0);
    const Eigen::Index points = std::max<Eigen::Index>(1, (n - kCameraDim + 1) / 3);
    std::vector<double> x, scale;
    const auto add = [&](MapEntryKind kind, long id) {
      MapEntry e;
      e.id = id;
      e.kind = kind;
      e.offset = static_cast<Eigen::Index>(x.size());
      state.layout.entries.push_back(e);
      if (kind == MapEntryKind::xyz) {
        const double z = depth(rng);
        x.insert(x.end(), {spread(rng) * z, spread(rng) * z, z});
        scale.insert(scale.end(), {0.05, 0.05, 0.05});
      } else {  // seen from near the origin, 3 m deep and known to ±0.05/m: convertible
        x.insert(x.end(), {0.1, -0.05, 0.3, 0.02, 0.0, 0.0});
        scale.insert(scale.end(), {0.01, 0.01, 0.05, 0.01, 0.01, 0.01});
      }
    };
    for (Eigen::Index p = 0; p < points; ++p) {
      if (p == 0 && inverse_depth == 0) add(MapEntryKind::inverse_depth, 1000);
      add(MapEntryKind::xyz, static_cast<long>(p));
    }
    if (inverse_depth == 1) add(MapEntryKind::inverse_depth, 1000);
    x.insert(x.end(), {0, 0, 0, 0, 0, 0, 0.1, 0, 0, 0, 0, 0});  // r, δφ, v, ω
    scale.insert(scale.end(), {0.01, 0.01, 0.01, 0.005, 0.005, 0.005, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05});
    const Eigen::Index N = static_cast<Eigen::Index>(x.size());
    state.x = Eigen::Map<const Eigen::VectorXd>(x.data(), N);
    // Rows correlated as a SLAM factor's are (off-diagonal entries 0.3/√N of the column scale).
    std::uniform_real_distribution<double> diag(0.5, 1.5);
    std::normal_distribution<double> off(0.0, 0.3 / std::sqrt(static_cast<double>(N)));
    S = Eigen::MatrixXd::Zero(N, N);
    for (Eigen::Index i = 0; i < N; ++i) {
      S(i, i) = diag(rng) * scale[static_cast<size_t>(i)];
      for (Eigen::Index j = i + 1; j < N; ++j) S(i, j) = off(rng) * scale[static_cast<size_t>(j)];
    }
  }
};

// Runs `op` on a fresh copy of the scene each iteration; the copy is not timed (BM_CopyFactor
// has its cost). Labels the state size actually used.
template <typename Op>
void run_feature_op(benchmark::State& st, const FeatureScene& scene, Op op) {
  for (auto _ : st) {
    st.PauseTiming();
    FilterState state = scene.state;
    Eigen::MatrixXd S = scene.S;
    st.ResumeTiming();
    const FeatureStatus status = op(&state, &S);
    if (!status.ok) {
      st.SkipWithError(status.what.c_str());
      break;
    }
    benchmark::DoNotOptimize(S.data());
  }
  st.counters["N"] = static_cast<double>(scene.state.x.size());
}

// Adding k inverse-depth features at once: args N, k. O(N·k²) flops and an O(N²) copy of S into
// the larger factor.
void BM_FeatureAddInverseDepth(benchmark::State& st) {
  const FeatureScene scene(st.range(0), -1);
  std::vector<NewFeature> features;
  for (long j = 0; j < st.range(1); ++j) {
    NewFeature f;
    f.id = 2000 + j;
    f.pixel = Eigen::Vector2d(100.0 + 55.0 * static_cast<double>(j), 140.0 + 25.0 * static_cast<double>(j));
    features.push_back(f);
  }
  run_feature_op(st, scene, [&](FilterState* state, Eigen::MatrixXd* S) {
    return add_inverse_depth_features_srukf(scene.camera, InverseDepthInitOptions{}, features, state, S);
  });
}

// Inverse depth → XYZ of one entry: args N, where (0: first in the map, the O(N²) case: every
// later row is re-triangularised; 1: last, in front of the camera block).
void BM_FeatureConvertToXyz(benchmark::State& st) {
  const FeatureScene scene(st.range(0), static_cast<int>(st.range(1)));
  run_feature_op(st, scene, [](FilterState* state, Eigen::MatrixXd* S) {
    return convert_to_xyz_factor(1000, ConversionOptions{}, state, S);
  });
}

// Deleting one XYZ feature: args N, where (0: the first in the map, O(3·N²); 1: the last).
void BM_FeatureDelete(benchmark::State& st) {
  const FeatureScene scene(st.range(0), -1);
  const long id = st.range(1) == 0 ? scene.state.layout.entries.front().id : scene.state.layout.entries.back().id;
  run_feature_op(st, scene, [id](FilterState* state, Eigen::MatrixXd* S) {
    return delete_features_factor({id}, state, S);
  });
}

BENCHMARK(BM_DowndateBlocked)->Args({200, 24})->Args({400, 24})->Args({800, 24})->Args({1600, 24});
BENCHMARK(BM_DowndateGenerators)
    ->ArgsProduct({{200, 400, 800, 1600}, {24, 40}, {16, 32, 48, 64}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DowndateSequential)->Args({200, 24})->Args({400, 24})->Args({800, 24});
BENCHMARK(BM_CopyFactor)->Args({200, 24})->Args({400, 24})->Args({800, 24})->Args({1600, 24});
BENCHMARK(BM_QrTallSkinny)->Args({200, 24})->Args({400, 24})->Args({800, 24});
BENCHMARK(BM_CholeskySemidefinite)->Arg(200)->Arg(400)->Arg(800);
BENCHMARK(BM_FeatureAddInverseDepth)->ArgsProduct({{200, 400, 800}, {1, 4, 8}})->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FeatureConvertToXyz)->ArgsProduct({{200, 400, 800}, {0, 1}})->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FeatureDelete)->ArgsProduct({{200, 400, 800}, {0, 1}})->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace srslam

// As the srslam binary runs, so that kernels are timed without page faults of fresh
// allocations or subnormal arithmetic (common/numeric_runtime.hpp).
int main(int argc, char** argv) {
  srslam::configure_numeric_runtime();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
