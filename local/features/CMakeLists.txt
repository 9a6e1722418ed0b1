# The feature life cycle's policy (map management) and one frame of tracking.
add_library(srslam_features
  map_management.cpp
  scene_depth.cpp
  one_point_ransac.cpp
  lockstep.cpp
  tracker.cpp
)
target_link_libraries(srslam_features PUBLIC srslam_filter)
