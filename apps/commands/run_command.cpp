// `srslam run`: the whole system on a dataset (apps/pipeline/run_pipeline.hpp).
#include <cstdio>
#include <memory>

#include "apps/commands/commands.hpp"
#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/run_manifest.hpp"
#include "common/error.hpp"
#include "apps/pipeline/localise_run.hpp"
#include "apps/pipeline/refine_run.hpp"
#include "apps/pipeline/run_pipeline.hpp"

namespace srslam {

void add_run_command(CLI::App& app) {
  auto o = std::make_shared<RunOptions>();
  auto print_config = std::make_shared<bool>(false);
  auto resume_dir = std::make_shared<std::string>();
  auto refine = std::make_shared<bool>(false);
  auto refine_options = std::make_shared<RefineOptions>();
  auto map_dir = std::make_shared<std::string>();
  auto localise = std::make_shared<bool>(false);
  CLI::App* sub = app.add_subcommand("run", "Track a dataset with submaps and close loops; write trajectory, map, summary");
  sub->add_option("--input", o->input_dir,
                  "Dataset folder (the on-disk format of `srslam simulate`), video file, image folder, TUM or EuRoC layout");
  sub->add_option("--calib", o->calib_path, "Calibration file for a video input (default: the layout's calib.yaml)");
  sub->add_option("--fps", o->fps, "Frame rate of a video input (replaces the container's timestamps)");
  sub->add_flag("--rescale-calib", o->rescale_calib,
                "Scale a calibration made for another image size (same aspect ratio) to the frames");
  sub->add_option("--inject-frame-fault", o->frame_faults,
                  "Test hook, video inputs: damage frames, KIND:FIRST:COUNT with KIND blank|drop|blur|occlude (repeatable)");
  // Test hooks of the reliability tests, hidden from --help: faults injected on purpose.
  sub->add_option("--inject-update-failure-every", o->faults.update_failure_every,
                  "Every N-th filter update fails its downdate and recovers")
      ->group("");
  sub->add_option("--inject-nan-observations", o->faults.nan_observation_fraction,
                  "Synthetic inputs: this fraction of the observations becomes NaN")
      ->group("");
  sub->add_option("--viz", o->viz_path,
                  "Video inputs: write the frames annotated with search ellipses, matches and the submap id to FILE.mp4");
  sub->add_flag("--live", o->live, "Video inputs: show the annotated frames in a window (needs a display)");
  sub->add_option("--out", o->out_dir, "Output folder");
  sub->add_option("--gt", o->gt_path, "Ground truth (TUM) to evaluate against; default: the dataset's own");
  sub->add_option("--config", o->config_path, "YAML file of settings (see --print-config)");
  sub->add_flag("--deterministic", o->deterministic, "Global layer inline at each submap close, fixed thread counts");
  sub->add_flag("--no-loop-closure", o->no_loop_closure, "Odometry edges only");
  sub->add_flag("--single-map", o->single_map, "One SRUKF map without the submap bound (for comparison)");
  sub->add_option("--max-frames", o->max_frames, "Stop after this many frames (0: all)");
  sub->add_flag("--print-config", *print_config,
                "Print every setting, commented, as a --config file and exit: the defaults for --input (without "
                "it, a synthetic dataset's), under --config if given");
  sub->add_option("--resume", *resume_dir,
                  "Finish the interrupted run in this output folder, with its own options (OUT/run.json)");
  sub->add_option("--map", *map_dir, "A finished run's output folder: the saved map for --localise (never written to)");
  sub->add_flag("--localise", *localise,
                "Track --input in the --map's frame: relocalise by appearance, track against its landmarks, start no map");
  sub->add_flag("--refine", *refine, "Then refine the finished run offline (srslam refine OUT)");
  add_refine_options(sub, refine_options.get());
  sub->callback([sub, o, print_config, resume_dir, refine, refine_options, map_dir, localise]() {
    // 0 is the default (the container's rate); given, it must mean a rate.
    if (sub->count("--fps") > 0 && !(o->fps > 0))
      throw InputError("--fps: must be a positive number of frames per second (got " + sub->get_option("--fps")->as<std::string>() + ")");
    const auto then_refine = [&](const std::string& out) {
      if (!*refine) return;
      refine_options->run_dir = out;
      refine_options->progress = o->progress;
      run_refine(*refine_options);
    };
    if (*localise || !map_dir->empty()) {
      if (!*localise) throw InputError("run: --map is the saved map for --localise; give --localise too (a saved map is not extended)");
      if (!resume_dir->empty() || *refine || o->deterministic || o->single_map || !o->viz_path.empty())
        throw InputError("run: --localise takes --map, --input, --calib, --fps, --gt, --max-frames and --out only");
      LocaliseOptions l;
      l.map_dir = *map_dir;
      l.input = o->input_dir;
      l.calib_path = o->calib_path;
      l.fps = o->fps;
      l.out_dir = o->out_dir;
      l.gt_path = o->gt_path;
      l.max_frames = o->max_frames;
      l.progress = o->progress;
      run_localise(l);
      return;
    }
    if (*print_config) {
      std::fputs(run_pipeline_config_yaml(*o).c_str(), stdout);
      return;
    }
    if (!resume_dir->empty()) {
      if (!o->input_dir.empty() || !o->out_dir.empty())
        throw InputError("run: --resume takes the options of the interrupted run; give it alone (no --input or --out)");
      RunOptions resumed = read_run_manifest(*resume_dir);
      resumed.resume = true;
      resumed.progress = o->progress;
      run_slam(resumed);
      then_refine(*resume_dir);
      return;
    }
    run_slam(*o);
    then_refine(o->out_dir);
  });
}

}  // namespace srslam
