#pragma once
// A finished run read back from its output folder: its options (OUT/run.json), its submap
// records, and its global layer replayed from them (the layer's state is a function of the
// records, docs/architecture.md). `srslam refine` and `srslam run --map DIR --localise` read
// a run this way; neither writes into it.
#include <map>
#include <string>
#include <vector>

#include "apps/pipeline/pipeline_config.hpp"
#include "apps/pipeline/run_pipeline.hpp"
#include "common/sim3.hpp"
#include "common/submap.hpp"
#include "global/mapper/global_mapper.hpp"

namespace srslam {

struct FinishedRecords {
  RunOptions options;           // the run's, out_dir = the folder
  PipelineConfig config;
  std::vector<Submap> submaps;  // closing order
  std::map<long, Sim3> bases;   // the outputs' bases (pose graph, or the join's with output.from_joining), first base's frame
  std::vector<LoopEdge> loops;  // accepted
};

// Throws InputError naming the file when DIR is not a completed run.
FinishedRecords read_finished_records(const std::string& dir);

}  // namespace srslam
