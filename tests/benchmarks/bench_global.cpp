// Google Benchmark of the global layer: optimize() on a 1000-base Sim(3) loop graph with
// noisy odometry that drifts in scale and about 50 noisy loops, a size that must
// solve in under 0.5 s; and one descriptor's lookup in the appearance index (what recall asks
// per corner) against an exhaustive scan, as the number of stored submaps grows. `build/bin/bench_global`; not a test, nothing here passes or fails.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "common/appearance_index.hpp"
#include "global/graph/sim3_ceres.hpp"
#include "global/graph/sim3_pose_graph.hpp"

namespace srslam {
namespace {

constexpr double kPi = 3.14159265358979323846;

Vector7d noise(std::mt19937_64& rng, double rho, double phi, double sigma) {
  std::normal_distribution<double> g(0.0, 1.0);
  Vector7d v;
  v << rho * g(rng), rho * g(rng), rho * g(rng), phi * g(rng), phi * g(rng), phi * g(rng), sigma * g(rng);
  return v;
}

Matrix7d whitening(double rho, double phi, double sigma) {
  Vector7d s;
  s << rho, rho, rho, phi, phi, phi, sigma;
  return s.cwiseInverse().asDiagonal();
}

// `nodes` bases on four laps of a 20 m circle, so base k and k + nodes/4 see the same place;
// a loop every `loop_stride` bases of the later laps.
Sim3PoseGraph make_graph(int nodes, int loop_stride, int threads) {
  const int lap = nodes / 4;
  std::vector<Sim3> truth;
  for (int k = 0; k < nodes; ++k) {
    const double a = 2.0 * kPi * k / lap;
    truth.emplace_back(SO3::exp(Eigen::Vector3d(0.0, 0.05 * std::sin(a), a)),
                       Eigen::Vector3d(20.0 * std::cos(a), 20.0 * std::sin(a), 0.3 * std::sin(2.0 * a)),
                       std::exp(0.2 * std::sin(0.5 * a)));
  }
  std::mt19937_64 rng(1);
  Sim3PoseGraphOptions options;
  options.threads = threads;
  Sim3PoseGraph graph(options);
  Sim3 dead_reckoning = truth[0];
  graph.add_node(0, dead_reckoning);
  Vector7d drift = Vector7d::Zero();
  drift(6) = 0.002;  // scale drift of 0.2 % per submap
  for (int k = 0; k + 1 < nodes; ++k) {
    const Sim3 Z = truth[k].inverse() * truth[k + 1] * Sim3::exp(drift + noise(rng, 0.02, 0.003, 0.003));
    dead_reckoning = dead_reckoning * Z;
    graph.add_node(k + 1, dead_reckoning);
    PoseGraphEdge e;
    e.from_id = k;
    e.to_id = k + 1;
    e.measurement = Z;
    e.sqrt_information = whitening(0.02, 0.003, 0.003);
    graph.add_edge(e);
  }
  for (int k = lap; k < nodes; k += loop_stride) {
    const int j = k % lap;
    PoseGraphEdge e;
    e.from_id = j;
    e.to_id = k;
    e.measurement = truth[j].inverse() * truth[k] * Sim3::exp(noise(rng, 0.03, 0.005, 0.005));
    e.sqrt_information = whitening(0.03, 0.005, 0.005);
    e.kind = PoseGraphEdgeKind::kLoop;
    graph.add_edge(e);
  }
  return graph;
}

void BM_PoseGraphOptimize(benchmark::State& st) {
  const Sim3PoseGraph original = make_graph(static_cast<int>(st.range(0)), 15, static_cast<int>(st.range(1)));
  int iterations = 0, rejected = 0;
  double final_cost = 0.0;
  for (auto _ : st) {
    st.PauseTiming();
    Sim3PoseGraph graph = original;
    st.ResumeTiming();
    const PoseGraphReport report = graph.optimize();
    iterations = report.iterations;
    rejected = static_cast<int>(report.rejected_loop_edges.size());
    final_cost = report.final_cost;
    if (report.status != PoseGraphStatus::kConverged) st.SkipWithError(report.message.c_str());
  }
  st.counters["edges"] = static_cast<double>(original.num_edges());
  st.counters["lm_iterations"] = iterations;
  st.counters["rejected"] = rejected;
  st.counters["final_cost"] = final_cost;
}
BENCHMARK(BM_PoseGraphOptimize)->Args({1000, 1})->Args({1000, 2})->Args({250, 1})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

// One edge's residual and both Jacobians, the per-edge cost of a Levenberg–Marquardt iteration.
void BM_EdgeEvaluate(benchmark::State& st) {
  std::mt19937_64 rng(2);
  const Sim3 T_i = Sim3::exp(noise(rng, 5.0, 1.0, 0.3));
  const Sim3 T_j = T_i * Sim3::exp(noise(rng, 0.5, 0.1, 0.05));
  const Sim3 Z = T_i.inverse() * T_j * Sim3::exp(noise(rng, 0.02, 0.003, 0.003));
  const std::unique_ptr<ceres::CostFunction> cost(Sim3RelativePoseCost::Create(Z, whitening(0.02, 0.003, 0.003)));
  double xi[kSim3AmbientSize], xj[kSim3AmbientSize], r[7], Ji[56], Jj[56];
  sim3_to_parameters(T_i, xi);
  sim3_to_parameters(T_j, xj);
  const double* blocks[2] = {xi, xj};
  double* jacobians[2] = {Ji, Jj};
  for (auto _ : st) {
    benchmark::DoNotOptimize(cost->Evaluate(blocks, r, jacobians));
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_EdgeEvaluate);

// `submaps` stored submaps of 30 random descriptors each (the video submaps' size); the query
// is a noisy copy of a stored one, so there is one true neighbour among random ones.
struct AppearanceScene {
  std::vector<BinaryDescriptor> stored;
  AppearanceIndex index;
  BinaryDescriptor query{};
  AppearanceScene(int submaps, int key_bits, int tables) : index(AppearanceIndexOptions{key_bits, tables}) {
    std::mt19937_64 rng(3);
    for (int s = 0; s < submaps; ++s) {
      std::vector<BinaryDescriptor> d(30);
      for (BinaryDescriptor& x : d)
        for (auto& b : x) b = static_cast<std::uint8_t>(rng() & 0xff);
      stored.insert(stored.end(), d.begin(), d.end());
      index.add(s, d);
    }
    query = stored[stored.size() / 2];
    for (int k = 0; k < 20; ++k) query[static_cast<size_t>(k % 32)] ^= static_cast<std::uint8_t>(1u << (k % 8));
  }
};

// Arguments: submaps, key bits, tables (10 × 16: the global layer's hashing; 8 × 40: recall's).
void BM_AppearanceNeighbours(benchmark::State& st) {
  const AppearanceScene scene(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)), static_cast<int>(st.range(2)));
  for (auto _ : st) benchmark::DoNotOptimize(scene.index.neighbours(scene.query, 256));
}
BENCHMARK(BM_AppearanceNeighbours)
    ->ArgsProduct({{10, 100, 1000, 10000}, {10}, {16}})
    ->ArgsProduct({{10, 100, 1000, 10000}, {8}, {40}})
    ->Unit(benchmark::kMicrosecond);

void BM_AppearanceExhaustiveScan(benchmark::State& st) {  // what recall did before the index
  const AppearanceScene scene(static_cast<int>(st.range(0)), 10, 1);
  for (auto _ : st) {
    int best = 257;
    for (const BinaryDescriptor& d : scene.stored) best = std::min(best, hamming_distance(scene.query, d));
    benchmark::DoNotOptimize(best);
  }
}
BENCHMARK(BM_AppearanceExhaustiveScan)->Arg(10)->Arg(100)->Arg(1000)->Arg(10000)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace srslam

BENCHMARK_MAIN();
