#pragma once
// Both global problems (the Sim(3) pose graph and submap joining) are sparse least squares
// solved by sparse Cholesky through SuiteSparse; this is the one place that says so.
#include <ceres/solver.h>

namespace srslam {

struct GlobalSolverOptions {
  int max_iterations = 50;
  int threads = 1;
  bool verbose = false;
};

ceres::Solver::Options make_sparse_cholesky_options(const GlobalSolverOptions& options);

}  // namespace srslam
