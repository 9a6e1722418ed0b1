# The state layout, the motion and measurement models, and the sigma-point schemes.
add_library(srslam_models
  sigma_points.cpp
  motion_model.cpp
  measurement_model.cpp
)
target_link_libraries(srslam_models PUBLIC srslam_common)
