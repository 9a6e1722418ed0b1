#include "common/numeric_runtime.hpp"

#include <Eigen/Core>
#include <malloc.h>
#include <xmmintrin.h>

namespace srslam {

void configure_numeric_runtime() {
  Eigen::setNbThreads(1);
  _mm_setcsr(_mm_getcsr() | 0x8040);  // FTZ | DAZ
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
}

}  // namespace srslam
