# Square-root factor algebra: rank-one updates and downdates, rank-m downdates, upper factors.
add_library(srslam_sqrt
  rank_one_update.cpp
  rank_m_downdate.cpp
  upper_factor.cpp
  symmetric_eigen.cpp
)
target_link_libraries(srslam_sqrt PUBLIC srslam_common)
