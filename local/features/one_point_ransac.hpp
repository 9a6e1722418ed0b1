#pragma once
// 1-point RANSAC (Civera, Grasa, Davison, Montiel, JFR 2010) on top of the χ² gate: the prior
// of the filter is so informative that one match fixes the rest of the frame, so a hypothesis
// needs a single measurement and a handful of hypotheses find an outlier-free consensus.
//
//   1. Hypotheses. A match chosen at random updates a copy of the filter (the filter's own
//      update, with that measurement alone); every other match is predicted from the copy's
//      mean, and those within `inlier_threshold_px` support it. The number of hypotheses adapts
//      to the best support so far: n = log(1 − p) / log(1 − ε).
//   2. The best-supported set (the low-innovation inliers) updates the filter.
//   3. Rescue. The remaining matches are predicted again with their 2×2 innovation blocks
//      after that update; those inside the χ² gate (high-innovation inliers: right, but far
//      from the prior's guess) update it as well, repeated while a round finds some. The rest
//      are rejected.
//
// Only the Filter interface is used (clone, restore, update, predict_measurements, the shared
// measurement model), so any of the four filters can be the one tested.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "local/filter/filter.hpp"

namespace srslam {

struct OnePointRansacOptions {
  double inlier_threshold_px = 2.0;   // support of a hypothesis: |z − h(x_hyp)| below this (2 σ_px)
  double success_probability = 0.99;  // p: at least one hypothesis from an inlier
  int max_hypotheses = 30;            // cap of the adaptive count
  int min_matches = 4;                // with fewer, the consensus step is skipped (gate only)
  double rescue_gate_probability = 0.99;  // χ²(2) gate of the high-innovation inliers
  int rescue_rounds = 3;  // rescues repeated while they find some (Civera et al.: one)
};

// The consensus of one frame, as indices into the matches given to select_low_innovation_inliers.
struct OnePointConsensus {
  std::vector<size_t> low_innovation;  // support of the best hypothesis (its own match included)
  std::vector<size_t> remaining;       // the others: candidates for the rescue
  int hypotheses = 0;
  long hypothesis_failures = 0;  // hypotheses whose one-match update the filter refused
  bool skipped = false;          // too few matches: every match is in low_innovation
};

// Step 1. `predicted` is `filter`'s last predict_measurements; `targets` index its targets (the
// update's `chosen`) and z holds their pixels. The filter is not changed. `seed` makes the draw
// repeatable.
OnePointConsensus select_low_innovation_inliers(const Filter& filter, const PredictedMeasurements& predicted,
                                                const std::vector<size_t>& targets,
                                                const std::vector<Eigen::Vector2d>& z,
                                                const OnePointRansacOptions& options, uint64_t seed);

// Step 3. `after` are the predictions, after the low-innovation update, of the remaining
// matches' targets (in the order of `z_remaining`). Returns the indices that pass the gate.
std::vector<size_t> rescue_high_innovation_inliers(const PredictedMeasurements& after,
                                                   const std::vector<Eigen::Vector2d>& z_remaining,
                                                   const OnePointRansacOptions& options);

// The adaptive number of hypotheses for an inlier ratio ε (Civera et al., eq. 5).
int hypotheses_needed(double inlier_ratio, double success_probability, int max_hypotheses);

}  // namespace srslam
