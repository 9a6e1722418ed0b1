#include <cstdio>
#include <memory>

#include "apps/commands/commands.hpp"
#include "common/error.hpp"
#include "datasets/render_dataset.hpp"
#include "datasets/synthetic_world.hpp"

namespace srslam {

int run_simulate(const SimulateCommandOptions& o) {
  if (o.out_dir.empty()) throw InputError("--out: an output folder is required");
  if (o.frames < 0 || o.frames > 10000000) throw InputError("--frames: must be in 1..10000000");
  if (o.known_point_count < 0 || o.known_point_count > 64) throw InputError("--known-points: must be in 0..64");
  if (!(o.pixel_sigma_px >= 0)) throw InputError("--pixel-sigma: must be non-negative");
  for (double f : {o.gross_outlier_fraction, o.wrong_association_fraction})
    if (!(f >= 0 && f <= 1)) throw InputError("--gross-outliers / --wrong-associations: fractions must be in [0, 1]");
  SyntheticOptions s;
  s.frames = o.frames;
  s.seed = o.seed;
  s.pixel_sigma_px = o.pixel_sigma_px;
  s.lens_distortion = o.lens_distortion;
  s.gross_outlier_fraction = o.gross_outlier_fraction;
  s.wrong_association_fraction = o.wrong_association_fraction;
  s.known_point_count = o.known_point_count;
  SyntheticReport report;
  const Dataset d = simulate_scenario(o.scenario, s, &report);
  write_dataset(o.out_dir, d);
  std::printf("simulate: %s, %zu frames, %zu landmarks, %zu observations, %zu known points -> %s\n",
              o.scenario.c_str(), d.groundtruth.size(), d.landmarks.size(), d.observations.size(),
              d.known_points.size(), o.out_dir.c_str());
  std::printf("simulate: fewest landmarks in view %ld", report.min_visible_seen);
  if (o.scenario == "tumble")
    std::printf("; impulses redrawn %ld, forced %ld", report.redrawn_impulses, report.forced_impulses);
  std::printf("\n");
  return 0;
}

namespace {

// `simulate --render`: the textured-room video instead of an observation dataset.
int run_simulate_render(const SimulateCommandOptions& o, RenderDatasetOptions r) {
  if (o.out_dir.empty()) throw InputError("--out: an output folder is required");
  if (o.frames < 0 || o.frames > 1000000) throw InputError("--frames: must be in 1..1000000");
  r.scenario = o.scenario;
  r.frames = o.frames;
  r.seed = o.seed;
  r.lens_distortion = o.lens_distortion;
  const RenderDatasetReport rep = write_rendered_dataset(o.out_dir, r);
  std::printf("simulate --render: %s, %ld frames %dx%d (%s), %zu quads, textures: %d photographs + %d procedural, "
              "path %.2f m -> %s\n",
              r.scenario.c_str(), rep.frames, r.width_px, r.height_px, rep.codec.c_str(), rep.quads, rep.photo_textures,
              rep.procedural_textures, rep.path_length_m, o.out_dir.c_str());
  return 0;
}

}  // namespace

void add_simulate_command(CLI::App& app) {
  auto o = std::make_shared<SimulateCommandOptions>();
  auto render = std::make_shared<bool>(false);
  auto r = std::make_shared<RenderDatasetOptions>();
  CLI::App* sub = app.add_subcommand("simulate", "Write a synthetic dataset (on-disk format: docs/architecture.md)");
  sub->add_option("--scenario", o->scenario, "grid, tumble, loop or figure8")->required();
  sub->add_option("--frames", o->frames, "Number of frames (default: two laps for loops, 500 otherwise; --render: a lap and a sixth)");
  sub->add_option("--seed", o->seed, "Random seed (non-negative)")->capture_default_str()->check(CLI::NonNegativeNumber);
  sub->add_option("--out", o->out_dir, "Output folder")->required();
  sub->add_option("--pixel-sigma", o->pixel_sigma_px, "Pixel noise sigma [px]")->capture_default_str();
  sub->add_flag("--distortion", o->lens_distortion, "Use a radial-tangential lens distortion");
  sub->add_option("--gross-outliers", o->gross_outlier_fraction, "Fraction of pixels replaced at random");
  sub->add_option("--wrong-associations", o->wrong_association_fraction,
                  "Fraction of observations labelled with another visible landmark's id");
  sub->add_option("--known-points", o->known_point_count, "Reference points written to known_points.txt")
      ->capture_default_str();
  sub->add_flag("--render", *render,
                "Write a rendered video of a textured room (video.mp4, groundtruth.txt, calib.yaml); loop or figure8");
  sub->add_option("--image-width", r->width_px, "--render: image width [px]")->capture_default_str();
  sub->add_option("--image-height", r->height_px, "--render: image height [px]")->capture_default_str();
  sub->add_option("--image-noise", r->noise_sigma_grey, "--render: pixel noise sigma [grey levels]")->capture_default_str();
  sub->add_option("--blur", r->blur_sigma_px, "--render: Gaussian blur sigma [px]")->capture_default_str();
  sub->add_option("--lap-seconds", r->lap_s, "--render: time for one lap [s]")->capture_default_str();
  sub->add_option("--textures", r->texture_dir, "--render: folder of photographs (default $SRSLAM_DATA/textures, "
                                                "else ../shared/datasets/textures; generated when absent)");
  sub->add_flag("--procedural-textures", r->procedural_textures_only, "--render: generated textures only");
  sub->callback([o, render, r]() {
    if (*render) run_simulate_render(*o, *r);
    else run_simulate(*o);
  });
}

}  // namespace srslam
