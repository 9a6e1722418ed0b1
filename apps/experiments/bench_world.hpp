#pragma once
// The benchmark's world: k points spread inside the camera's view at 3–8 m, a camera that
// drifts slowly sideways and turns a little, so every point stays measurable for the whole
// run and the filters do the same work at every frame. The K points measured in a frame
// rotate through the map, so every feature is updated over time.
#include <cstdint>

#include "datasets/dataset.hpp"

namespace srslam {

Dataset make_bench_dataset(long points, long frames, long observed_per_frame, uint64_t seed);

}  // namespace srslam
