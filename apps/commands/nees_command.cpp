// `srslam nees`: the paper's consistency figures (Fig. 2, the UKF–SRUKF NEES difference; Fig. 3,
// ANEES against frame with the χ² bounds), measured by run_nees_experiment.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "apps/commands/commands.hpp"
#include "apps/experiments/nees_experiment.hpp"
#include "apps/plots/gnuplot.hpp"
#include "common/atomic_file.hpp"
#include "common/error.hpp"

namespace srslam {

namespace {

// JSON has no NaN: a frame no run reached is null.
nlohmann::json finite_or_null(const std::vector<double>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(std::isfinite(x) ? nlohmann::json(x) : nlohmann::json());
  return a;
}

std::string diff_plot_path(const std::string& plot) {
  std::filesystem::path p(plot);
  return (p.parent_path() / (p.stem().string() + "_diff" + p.extension().string())).string();
}

}  // namespace

int run_nees(const NeesCommandOptions& c) {
  NeesOptions o;
  o.scenario = c.scenario;
  o.runs = c.runs;
  o.frames = c.frames;
  o.filters = split_comma_list(c.filters);
  o.seed = c.seed;
  o.sigma_scheme = parse_sigma_scheme(c.sigma_scheme);
  o.threads = c.threads;
  o.inject_update_failure_every = c.inject_update_failure_every;
  const NeesResult r = run_nees_experiment(o);

  nlohmann::json out;
  out["scenario"] = c.scenario;
  out["sigma_scheme"] = c.sigma_scheme;
  out["frames"] = r.frames;
  out["runs"] = r.runs;
  out["seed"] = c.seed;
  out["bounds"]["lower"] = r.lower_bound;
  out["bounds"]["upper"] = r.upper_bound;
  out["ukf_srukf_max_norm_diff"] = r.ukf_srukf_max_norm_diff >= 0 ? nlohmann::json(r.ukf_srukf_max_norm_diff) : nlohmann::json();
  out["ukf_srukf_norm_diff"] = finite_or_null(r.ukf_srukf_norm_diff);
  out["lockstep_realigned_steps"] = r.realigned_steps;
  out["refused_feature_operations"] = r.refused_feature_operations;
  out["max_state_dim"] = r.max_state_dim;
  out["mean_visible_features"] = r.mean_visible_features;
  std::printf("nees %s, %d runs x %ld frames, scheme %s: bounds [%.3f, %.3f]\n", c.scenario.c_str(), r.runs, r.frames,
              c.sigma_scheme.c_str(), r.lower_bound, r.upper_bound);
  for (size_t f = 0; f < r.filters.size(); ++f) {
    const NeesFilterResult& fr = r.per_filter[f];
    const std::string& name = r.filters[f];
    out["filters"][name]["anees"] = finite_or_null(fr.anees);
    out["filters"][name]["runs_alive"] = fr.runs_alive;
    out["filters"][name]["mean_anees"] = std::isfinite(fr.mean_anees) ? nlohmann::json(fr.mean_anees) : nlohmann::json();
    out["filters"][name]["first_frame_out_of_bounds"] = fr.first_frame_out;
    out["filters"][name]["sustained_exit_frame"] = fr.sustained_exit_frame;
    out["fraction_in_bounds"][name] = fr.fraction_in_bounds;
    out["failures"][name] = fr.failures;
    out["failure_reasons"][name] = fr.failure_reasons;
    for (const std::string& why : fr.failure_reasons) std::printf("  %s failed: %s\n", name.c_str(), why.c_str());
    out["recoveries"][name] = fr.recoveries;
    std::printf("  %-12s mean ANEES %8.3f  in bounds %5.1f%%  first out %5ld  above from %5ld  failures %ld  recoveries %ld\n",
                name.c_str(), fr.mean_anees, 100 * fr.fraction_in_bounds, fr.first_frame_out, fr.sustained_exit_frame,
                fr.failures, fr.recoveries);
  }
  if (r.ukf_srukf_max_norm_diff >= 0) std::printf("  ukf_srukf_max_norm_diff %.3g\n", r.ukf_srukf_max_norm_diff);
  std::printf("  max state dimension %ld, mean matched features %.1f, lockstep steps redone centrally %ld, "
              "feature operations refused %ld\n",
              r.max_state_dim, r.mean_visible_features, r.realigned_steps, r.refused_feature_operations);
  if (!c.json_path.empty()) write_file_atomically(c.json_path, out.dump(1) + "\n");
  if (!c.plot_path.empty()) {
    std::vector<PlotSeries> series;
    for (size_t f = 0; f < r.filters.size(); ++f) {
      PlotSeries s;
      s.title = r.filters[f];
      s.style = "lines";
      for (size_t k = 0; k < r.per_filter[f].anees.size(); ++k)
        if (std::isfinite(r.per_filter[f].anees[k])) s.points.push_back({static_cast<double>(k), r.per_filter[f].anees[k]});
      series.push_back(s);
    }
    PlotOptions po;
    po.title = "Camera-pose ANEES, " + c.scenario + ", " + std::to_string(r.runs) + " runs (" + c.sigma_scheme + ")";
    po.x_label = "frame";
    po.y_label = "ANEES (6 DoF)";
    po.log_y = true;
    po.horizontal_lines_y = {r.lower_bound, r.upper_bound};
    write_plot_png(c.plot_path, series, po);
    if (r.ukf_srukf_max_norm_diff >= 0) {
      PlotSeries d;
      d.title = "max over runs |NEES_ukf - NEES_srukf| / NEES_ukf";
      d.style = "lines";
      for (size_t k = 0; k < r.ukf_srukf_norm_diff.size(); ++k)
        if (r.ukf_srukf_norm_diff[k] > 0) d.points.push_back({static_cast<double>(k), r.ukf_srukf_norm_diff[k]});
      PlotOptions pd;
      pd.title = "UKF vs SRUKF: normalised NEES difference, " + c.scenario;
      pd.x_label = "frame";
      pd.y_label = "normalised difference";
      pd.log_y = true;
      write_plot_png(diff_plot_path(c.plot_path), {d}, pd);
    }
  }
  return 0;
}

void add_nees_command(CLI::App& app) {
  auto o = std::make_shared<NeesCommandOptions>();
  CLI::App* sub = app.add_subcommand("nees", "Consistency of the filters over Monte-Carlo runs (the paper's Figs. 2-3)");
  sub->add_option("--scenario", o->scenario, "grid or tumble")->capture_default_str();
  sub->add_option("--runs", o->runs, "Monte-Carlo runs")->capture_default_str();
  sub->add_option("--frames", o->frames, "Frames per run")->capture_default_str();
  sub->add_option("--filters", o->filters, "Comma-separated filters (ekf, ukf, srukf, srukf_dense)")->capture_default_str();
  sub->add_option("--scheme", o->sigma_scheme, "Sigma-point scheme: paper, scaled, cubature, central")->capture_default_str();
  sub->add_option("--seed", o->seed, "Random seed")->capture_default_str();
  sub->add_option("--threads", o->threads, "Runs in parallel (results do not depend on it)")->capture_default_str();
  sub->add_option("--inject-update-failure-every", o->inject_update_failure_every,
                  "Fault injection: every n-th update of the unscented filters fails and recovers (0: never)")
      ->capture_default_str();
  sub->add_option("--json", o->json_path, "Write the figures as JSON");
  sub->add_option("--plot", o->plot_path, "Write the ANEES plot (PNG) and, beside it, <name>_diff.png");
  sub->callback([o]() { run_nees(*o); });
}

}  // namespace srslam
