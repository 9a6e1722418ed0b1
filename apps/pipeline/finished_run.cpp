#include "apps/pipeline/finished_run.hpp"

#include <fstream>
#include <nlohmann/json.hpp>

#include "apps/pipeline/run_inputs.hpp"
#include "apps/pipeline/run_manifest.hpp"
#include "common/error.hpp"
#include "global/mapper/submap_joiner.hpp"

namespace srslam {

FinishedRecords read_finished_records(const std::string& dir) {
  const std::string summary_path = dir + "/summary.json";
  std::ifstream summary_in(summary_path);
  if (!summary_in) throw InputError(summary_path + ": cannot open (is " + dir + " the --out of a srslam run?)");
  nlohmann::json summary;
  try {
    summary = nlohmann::json::parse(summary_in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(summary_path + ": not JSON: " + e.what());
  }
  if (!summary.value("completed", false))
    throw InputError(summary_path + ": the run did not complete (\"completed\": false); finish it with srslam run --resume " + dir);
  FinishedRecords run;
  run.options = read_run_manifest(dir);
  run.options.progress = false;
  run.config = run_config(run.options);
  run.submaps = read_closed_submaps(dir + "/submaps");
  if (run.submaps.empty()) throw InputError(dir + "/submaps: no submap records");

  PipelineConfig& cfg = run.config;
  cfg.global.pose_graph.threads = 1;
  cfg.joining.solver.threads = 1;
  GlobalMapper mapper(cfg.global);
  SubmapJoiner joiner(cfg.joining);
  for (const Submap& s : run.submaps) {
    mapper.add_submap(s);
    if (cfg.outputs_from_joining) joiner.add(s);
  }
  for (const long id : mapper.base_ids())
    if (const auto T = mapper.base_pose(id)) run.bases[id] = *T;
  if (cfg.outputs_from_joining) {
    const JoinedMap& joined = joiner.join(mapper);
    if (joined.usable)
      for (const auto& [id, T] : joined.solve.bases) run.bases[id] = T;
  }
  run.loops = mapper.accepted_loop_edges();
  return run;
}

}  // namespace srslam
