add_library(srslam_global
  solver_options.cpp
)
target_link_libraries(srslam_global PUBLIC srslam_common Ceres::ceres)
