#include "global/graph/solver_options.hpp"

namespace srslam {

ceres::Solver::Options make_sparse_cholesky_options(const GlobalSolverOptions& o) {
  ceres::Solver::Options s;
  s.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  s.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  s.max_num_iterations = o.max_iterations;
  s.num_threads = o.threads;
  s.minimizer_progress_to_stdout = o.verbose;
  s.logging_type = o.verbose ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
  return s;
}

}  // namespace srslam
