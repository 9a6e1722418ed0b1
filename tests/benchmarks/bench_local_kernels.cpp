// Google Benchmark of the local layer's kernels at the sizes of the paper's comparison, to
// see where a frame's time goes: `build/bin/bench_local_kernels`. Not a test: nothing here
// passes or fails.
#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>
#include <random>

#include "local/rank_m_downdate.hpp"
#include "local/rank_one_update.hpp"
#include "local/upper_factor.hpp"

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

BENCHMARK(BM_DowndateBlocked)->Args({200, 24})->Args({400, 24})->Args({800, 24})->Args({1600, 24});
BENCHMARK(BM_DowndateGenerators)
    ->ArgsProduct({{200, 400, 800, 1600}, {24, 40}, {16, 32, 48, 64}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DowndateSequential)->Args({200, 24})->Args({400, 24})->Args({800, 24});
BENCHMARK(BM_CopyFactor)->Args({400, 24})->Args({1600, 24});
BENCHMARK(BM_QrTallSkinny)->Args({200, 24})->Args({400, 24})->Args({800, 24});
BENCHMARK(BM_CholeskySemidefinite)->Arg(200)->Arg(400)->Arg(800);

}  // namespace
}  // namespace srslam

BENCHMARK_MAIN();
