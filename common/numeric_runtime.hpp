#pragma once
// How every srslam process runs the numerics: the executable, the benchmarks and the tests
// that print timings call this first, so that what they measure is what a user's run does.
namespace srslam {

// - No Eigen GEMM threads: parallelism lives at the sigma-point level (OpenMP), and Eigen's
//   own threading competed with it and measured slower (docs/findings.md).
// - Denormals flushed to zero: the factor's far off-diagonal entries decay through the
//   subnormal range in the first frames, where each operation on them costs ~100 cycles.
// - Large temporaries kept off mmap: the filters allocate and free matrices of a few hundred
//   kB to a few MB every frame (a factor grows by 6k rows when k features start); served by
//   mmap, each would be page-faulted and zeroed anew, and on this virtual machine a page fault
//   costs microseconds (measured: 85 % of an N = 200 initialisation's time without this).
void configure_numeric_runtime();

}  // namespace srslam
