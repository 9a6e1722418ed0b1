// `srslam bench`: the paper's Fig. 4, measured. Every filter runs in lockstep on the same
// frames; each call is timed separately, and the medians, slopes and ratios all come from
// one run on one machine.
#include <Eigen/Core>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "apps/commands/commands.hpp"
#include "apps/experiments/bench_world.hpp"
#include "apps/experiments/filter_experiment.hpp"
#include "apps/plots/gnuplot.hpp"
#include "local/features/one_point_ransac.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"
#include "datasets/synthetic_world.hpp"

namespace srslam {

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

// Least-squares slope of log(y) against log(x).
double log_log_slope(const std::vector<double>& x, const std::vector<double>& y) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = static_cast<double>(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const double a = std::log(x[i]), b = std::log(y[i]);
    sx += a, sy += b, sxx += a * a, sxy += a * b;
  }
  const double den = n * sxx - sx * sx;
  return n >= 2 && den > 0 ? (n * sxy - sx * sy) / den : 0.0;
}

// GFLOP/s of a plain GEMM of the update's shape at this state size (an N × N matrix times N × M),
// measured in this run with the filters' threads: the rate their flop floors are taken at.
double measure_gemm_gflops(Eigen::Index n, Eigen::Index m) {
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(n, n), B = Eigen::MatrixXd::Random(n, m);
  Eigen::MatrixXd C(n, m);
  std::vector<double> s;
  for (int rep = 0; rep < 100; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    C.noalias() = A * B;
    s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return 2.0 * n * n * m / median(s) / 1e9 + 0.0 * C(0, 0);
}

// Nominal flops of one frame (dominant terms only, a multiply-add counted as 2), so that
// GFLOP/s says how well each filter uses the machine; at the GEMM rate they are its floor:
//   ekf          P −= W Wᵀ (symmetric rank M): N²M; P Hᵀ from sparse H: 2·N·M·18
//   ukf          predict P = DᵀD over 2(N+6) rows: 4(N+6)N²; update P_xy = SᵀD and P −= P_xy Kᵀ: 4N²M;
//                two Cholesky factorisations: 2N³/3
//   srukf_dense  predict QR of 2(N+6) × N: 4(N+6)N² − 2N³/3; update SᵀD: 2N²M; M rank-1 downdates: 2N²M
//   srukf        predict QR of (N+36) × 12: 288N; update blocked downdate: 2N²M; mean Sᵀ(A t): N²
double nominal_flops(const std::string& f, double N, double M) {
  if (f == "ekf") return N * N * M + 36 * N * M;
  if (f == "ukf") return 4 * (N + 6) * N * N + 4 * N * N * M + 2 * N * N * N / 3;
  if (f == "srukf_dense") return 4 * (N + 6) * N * N - 2 * N * N * N / 3 + 4 * N * N * M;
  return 288 * N + 2 * N * N * M + N * N;
}

}  // namespace

std::vector<std::string> split_comma_list(const std::string& s) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= s.size()) {
    const size_t comma = s.find(',', start);
    const std::string item = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (!item.empty()) out.push_back(item);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

namespace {

// The filters to time, each checked by making it once; the structured SRUKF first, as the
// reference of the lockstep: it takes every decision.
std::vector<std::string> bench_filters(const std::string& list) {
  std::vector<std::string> filters = split_comma_list(list);
  for (const std::string& f : filters) make_filter(f, PinholeRadTanCamera(synthetic_camera(false)), {});
  filters.erase(std::remove(filters.begin(), filters.end(), "srukf"), filters.end());
  filters.insert(filters.begin(), "srukf");
  return filters;
}

// What the run measured, per filter and state size: the medians of predict_ms, innovation_ms,
// update_ms and total_ms over the frames, and the total's GFLOP/s.
struct BenchFigures {
  std::vector<long> sizes;  // the state dimensions N = 12 + 3k, in the order run
  std::map<std::string, std::map<std::string, std::vector<double>>> per_filter;
  double max_mean = 0, max_cov = 0;  // the largest relative differences, srukf against ukf
  std::vector<double> gemm_gflops;   // per size, N × N times N × M
};

// One state size's world for the filters: the synthetic frames of k features, the camera, the
// start every filter begins from, and the filters' options.
struct BenchWorld {
  BenchWorld(const BenchCommandOptions& o, long k)
      : data(make_bench_dataset(k, o.frames, o.observed, o.seed)), camera(data.calibration) {
    XyzMapOptions mo;
    mo.feature_count = static_cast<size_t>(k);
    mo.seed = o.seed;
    start = build_xyz_start(data, mo);
    filter_options.sigma_pixel_px = 0.5;
    filter_options.sigma_scheme = parse_sigma_scheme(o.sigma_scheme);
    filter_options.blocked_update = !o.sequential_update;
  }
  Dataset data;
  PinholeRadTanCamera camera;
  ExperimentStart start;
  FilterOptions filter_options;
};

// Every frame but the first of one state size (k features), the filters in lockstep from one
// start; also widens the SRUKF–UKF differences in `figures`.
std::vector<std::vector<StepTimes>> time_lockstep(const BenchCommandOptions& o, const std::vector<std::string>& filters,
                                                  long k, long N, BenchFigures* figures) {
  const BenchWorld world(o, k);
  const Dataset& data = world.data;
  const PinholeRadTanCamera& camera = world.camera;
  const ExperimentStart& start = world.start;
  const FilterOptions& fo = world.filter_options;
  std::vector<std::unique_ptr<Filter>> owned;
  std::vector<Filter*> ptrs;
  for (const std::string& f : filters) {
    owned.push_back(make_filter(f, camera, fo));
    owned.back()->initialise(start.state, start.covariance);
    ptrs.push_back(owned.back().get());
  }
  LockstepRunner runner(ptrs);
  std::vector<std::vector<StepTimes>> times(filters.size());
  const Filter* ukf = nullptr;
  for (size_t f = 0; f < filters.size(); ++f)
    if (filters[f] == "ukf") ukf = ptrs[f];
  for (long frame = 1; frame < o.frames; ++frame) {
    const double dt = data.groundtruth[frame].timestamp_s - data.groundtruth[frame - 1].timestamp_s;
    const LockstepStep s =
        step_frame(runner, dt, frame_measurements(data, frame, start.state.layout, static_cast<size_t>(o.observed)));
    for (size_t f = 0; f < filters.size(); ++f) {
      if (!s.predict[f].ok || (!s.update.empty() && !s.update[f].ok))
        throw InputError("bench: filter " + filters[f] + " failed at N = " + std::to_string(N) + ", frame " +
                         std::to_string(frame));
      if (frame > 1) times[f].push_back(s.times[f]);  // the first frame warms caches and allocators
    }
    if (ukf) {
      figures->max_mean = std::max(figures->max_mean, relative_mean_difference(*ptrs[0], *ukf));
      figures->max_cov = std::max(figures->max_cov, relative_covariance_difference(*ptrs[0], *ukf));
    }
  }
  return times;
}

// The frame as the tracker does it (local/features/tracker.cpp), per filter on its own: predict,
// the search regions of every map entry, one-point RANSAC's hypotheses over the M measured
// (each a clone, a one-match update and a prediction of the others), the update with the
// consensus. Median ms per frame over the frames but the first.
std::vector<double> time_as_tracker(const BenchCommandOptions& o, const std::vector<std::string>& filters, long k,
                                    std::vector<double>* hypotheses) {
  const BenchWorld world(o, k);
  const Dataset& data = world.data;
  const PinholeRadTanCamera& camera = world.camera;
  const ExperimentStart& start = world.start;
  const FilterOptions& fo = world.filter_options;
  OnePointRansacOptions ro;
  ro.inlier_threshold_px = 2.0 * fo.sigma_pixel_px;
  std::vector<double> out;
  for (const std::string& name : filters) {
    std::unique_ptr<Filter> f = make_filter(name, camera, fo);
    f->initialise(start.state, start.covariance);
    std::vector<double> ms, hyp;
    for (long frame = 1; frame < o.frames; ++frame) {
      const double dt = data.groundtruth[frame].timestamp_s - data.groundtruth[frame - 1].timestamp_s;
      const FrameMeasurements m =
          frame_measurements(data, frame, start.state.layout, static_cast<size_t>(o.observed));
      const auto t0 = std::chrono::steady_clock::now();
      if (!f->predict(dt, StepForm::configured).ok) throw InputError("bench --as-tracker: " + name + " predict failed");
      std::vector<MeasurementTarget> every;  // the search regions of every map entry
      for (size_t e = 0; e < f->state().layout.entries.size(); ++e) every.push_back({MeasurementTarget::Kind::state_entry, e, {}});
      const PredictedMeasurements all = f->predict_measurements(every);
      std::vector<size_t> chosen;
      std::vector<Eigen::Vector2d> z;
      for (size_t t = 0; t < m.targets.size(); ++t)
        if (m.targets[t].kind == MeasurementTarget::Kind::state_entry && all.predictable[m.targets[t].entry]) {
          chosen.push_back(m.targets[t].entry);
          z.push_back(m.z.segment<2>(2 * static_cast<Eigen::Index>(t)));
        }
      const OnePointConsensus c =
          select_low_innovation_inliers(*f, all, chosen, z, ro, o.seed + static_cast<uint64_t>(frame));
      std::vector<size_t> inliers;
      Eigen::VectorXd zin(2 * static_cast<Eigen::Index>(c.low_innovation.size()));
      for (size_t i = 0; i < c.low_innovation.size(); ++i) {
        inliers.push_back(chosen[c.low_innovation[i]]);
        zin.segment<2>(2 * static_cast<Eigen::Index>(i)) = z[c.low_innovation[i]];
      }
      if (!inliers.empty() && !f->update(inliers, zin, StepForm::configured).ok)
        throw InputError("bench --as-tracker: " + name + " update failed");
      if (frame > 1) {
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        hyp.push_back(c.hypotheses);
      }
    }
    out.push_back(median(ms));
    if (hypotheses) hypotheses->push_back(median(hyp));
  }
  return out;
}

// One requested state size, rounded to 12 + 3k, timed and added to `figures`.
void measure_size(const BenchCommandOptions& o, const std::vector<std::string>& filters, long requested,
                  BenchFigures* figures) {
  if (requested < 15) throw InputError("--sizes: each state size must be at least 15 (12 camera + one point)");
  const long k = std::max(1L, std::lround((requested - 12) / 3.0));
  const long N = 12 + 3 * k;
  figures->sizes.push_back(N);
  const std::vector<std::vector<StepTimes>> times = time_lockstep(o, filters, k, N, figures);
  const double gemm_gflops = measure_gemm_gflops(N, 2 * o.observed);
  figures->gemm_gflops.push_back(gemm_gflops);
  for (size_t f = 0; f < filters.size(); ++f) {
    std::vector<double> p, in, up, tot;
    for (const StepTimes& t : times[f]) {
      p.push_back(t.predict_ms);
      in.push_back(t.innovation_ms);
      up.push_back(t.update_ms);
      tot.push_back(t.predict_ms + t.innovation_ms + t.update_ms);
    }
    auto& row = figures->per_filter[filters[f]];
    row["predict_ms"].push_back(median(p));
    row["innovation_ms"].push_back(median(in));
    row["update_ms"].push_back(median(up));
    row["total_ms"].push_back(median(tot));
    row["gflops"].push_back(nominal_flops(filters[f], N, 2.0 * o.observed) / (median(tot) * 1e-3) / 1e9);
    row["floor_ms"].push_back(nominal_flops(filters[f], N, 2.0 * o.observed) / (gemm_gflops * 1e9) * 1e3);
    row["over_floor"].push_back(median(tot) / row["floor_ms"].back());
  }
  if (o.as_tracker) {
    std::vector<double> hypotheses;
    const std::vector<double> tracker_ms = time_as_tracker(o, filters, k, &hypotheses);
    for (size_t f = 0; f < filters.size(); ++f) {
      figures->per_filter[filters[f]]["as_tracker_ms"].push_back(tracker_ms[f]);
      figures->per_filter[filters[f]]["as_tracker_hypotheses"].push_back(hypotheses[f]);
    }
  }
  std::printf("bench: N = %ld done\n", N);
  std::fflush(stdout);
}

// The figures as JSON, with each filter's log-log slope over N >= 200, the SRUKF/EKF ratio
// and the SRUKF–UKF identity; the same printed as a table.
nlohmann::json bench_report(const BenchCommandOptions& o, const std::vector<std::string>& filters,
                            const BenchFigures& figures) {
  const std::vector<long>& sizes = figures.sizes;
  nlohmann::json out;
  out["sizes"] = sizes;
  out["observed"] = o.observed;
  out["frames"] = o.frames;
  out["sigma_scheme"] = o.sigma_scheme;
  out["update"] = o.sequential_update ? "sequential" : "blocked";
  out["gemm_gflops"] = figures.gemm_gflops;
  out["threads"] = o.threads;
  std::printf("%-12s %6s %10s %10s %10s %10s %8s %10s %6s\n", "filter", "N", "predict", "innov", "update", "total",
              "GFLOP/s", "floor", "×floor");
  for (const std::string& f : filters) {
    const auto& row = figures.per_filter.at(f);
    std::vector<double> xs, ys;
    for (size_t i = 0; i < sizes.size(); ++i) {
      std::printf("%-12s %6ld %10.4f %10.4f %10.4f %10.4f %8.2f %10.4f %6.2f\n", f.c_str(), sizes[i],
                  row.at("predict_ms")[i], row.at("innovation_ms")[i], row.at("update_ms")[i], row.at("total_ms")[i],
                  row.at("gflops")[i], row.at("floor_ms")[i], row.at("over_floor")[i]);
      if (sizes[i] >= 200) {
        xs.push_back(static_cast<double>(sizes[i]));
        ys.push_back(row.at("total_ms")[i]);
      }
    }
    for (const auto& [key, values] : row) out["filters"][f][key] = values;
    out["slope"][f] = log_log_slope(xs, ys);
    std::printf("%-12s slope (N >= 200) %.3f\n", f.c_str(), out["slope"][f].get<double>());
  }
  if (figures.per_filter.count("ekf")) {
    const std::vector<double>& srukf = figures.per_filter.at("srukf").at("total_ms");
    const std::vector<double>& ekf = figures.per_filter.at("ekf").at("total_ms");
    std::vector<double> ratio;
    for (size_t i = 0; i < sizes.size(); ++i) ratio.push_back(srukf[i] / ekf[i]);
    out["ratio_srukf_ekf"] = ratio;
    for (size_t i = 0; i < sizes.size(); ++i) std::printf("srukf/ekf at N = %ld: %.2f\n", sizes[i], ratio[i]);
    if (o.as_tracker) {
      const std::vector<double>& s_t = figures.per_filter.at("srukf").at("as_tracker_ms");
      const std::vector<double>& e_t = figures.per_filter.at("ekf").at("as_tracker_ms");
      std::vector<double> tracker_ratio;
      for (size_t i = 0; i < sizes.size(); ++i) tracker_ratio.push_back(s_t[i] / e_t[i]);
      out["ratio_srukf_ekf_as_tracker"] = tracker_ratio;
      for (size_t i = 0; i < sizes.size(); ++i)
        std::printf("as the tracker, srukf/ekf at N = %ld: %.2f (%.4f / %.4f ms)\n", sizes[i], tracker_ratio[i], s_t[i],
                    e_t[i]);
    }
  }
  const bool with_ukf = std::find(filters.begin(), filters.end(), "ukf") != filters.end();
  // Without the UKF there is nothing to compare against: null, not a reassuring zero.
  out["identity"]["max_rel_diff_mean"] = with_ukf ? nlohmann::json(figures.max_mean) : nlohmann::json();
  out["identity"]["max_rel_diff_cov"] = with_ukf ? nlohmann::json(figures.max_cov) : nlohmann::json();
  std::printf("gemm (N × N times N × %ld, %d threads):", 2 * o.observed, o.threads);
  for (size_t i = 0; i < sizes.size(); ++i) std::printf(" %.1f", figures.gemm_gflops[i]);
  std::printf(" GFLOP/s");
  if (with_ukf) std::printf("; srukf vs ukf: mean %.3g, covariance %.3g", figures.max_mean, figures.max_cov);
  std::printf("\n");
  return out;
}

// Median time per frame against N, log-log, one line per filter.
void write_bench_plot(const std::string& path, const std::vector<std::string>& filters, const BenchFigures& figures,
                      long observed) {
  std::vector<PlotSeries> series;
  for (const std::string& f : filters) {
    PlotSeries s;
    s.title = f;
    const std::vector<double>& total = figures.per_filter.at(f).at("total_ms");
    for (size_t i = 0; i < figures.sizes.size(); ++i)
      s.points.push_back({static_cast<double>(figures.sizes[i]), total[i]});
    series.push_back(s);
  }
  PlotOptions po;
  po.title = "Time per frame against state size (" + std::to_string(observed) + " features measured)";
  po.x_label = "state size N";
  po.y_label = "median time per frame [ms]";
  po.log_x = po.log_y = true;
  write_plot_png(path, series, po);
}

}  // namespace

int run_bench(const BenchCommandOptions& options) {
  BenchCommandOptions o = options;
  if (o.threads < 0) throw InputError("--threads: must be ≥ 1 (0: OMP_NUM_THREADS), got " + std::to_string(o.threads));
  if (o.threads == 0) o.threads = omp_get_max_threads();
  // The same count for the filters' OpenMP regions, for Eigen's own products (the EKF's) and
  // for the GEMM reference.
  omp_set_num_threads(o.threads);
  Eigen::setNbThreads(o.threads);
  if (o.sizes.empty()) throw InputError("--sizes: give at least one state size");
  if (o.observed < 1) throw InputError("--observed: must be at least 1");
  if (o.frames < 3) throw InputError("--frames: must be at least 3");
  const std::vector<std::string> filters = bench_filters(o.filters);
  BenchFigures figures;
  for (long requested : o.sizes) measure_size(o, filters, requested, &figures);
  const nlohmann::json out = bench_report(o, filters, figures);
  if (!o.json_path.empty()) write_file_atomically(o.json_path, out.dump(2) + "\n");
  if (!o.plot_path.empty()) write_bench_plot(o.plot_path, filters, figures, o.observed);
  return 0;
}

void add_bench_command(CLI::App& app) {
  auto o = std::make_shared<BenchCommandOptions>();
  CLI::App* sub = app.add_subcommand("bench", "Time the four filters against state size (the paper's Fig. 4)");
  sub->add_option("--sizes", o->sizes, "State dimensions N (rounded to 12 + 3k)")->delimiter(',')->capture_default_str();
  sub->add_option("--observed", o->observed, "Features measured per frame")->capture_default_str();
  sub->add_option("--frames", o->frames, "Frames per size")->capture_default_str();
  sub->add_option("--filters", o->filters, "Comma-separated filters")->capture_default_str();
  sub->add_option("--scheme", o->sigma_scheme, "Sigma-point scheme: paper, scaled, cubature, central")->capture_default_str();
  sub->add_flag("--sequential-update", o->sequential_update, "srukf: M rank-1 downdates instead of the level-3 form");
  sub->add_option("--seed", o->seed, "Random seed")->capture_default_str();
  sub->add_flag("--as-tracker", o->as_tracker,
                "Also time each frame as the tracker does it: every map entry predicted, one-point RANSAC, the update");
  sub->add_option("--threads", o->threads, "Threads of the filters and the GEMM reference (default: OMP_NUM_THREADS)");
  sub->add_option("--json", o->json_path, "Write the figures as JSON");
  sub->add_option("--plot", o->plot_path, "Write a log-log plot (PNG)");
  sub->callback([o]() { run_bench(*o); });
}

}  // namespace srslam
