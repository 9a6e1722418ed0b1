add_library(srslam_global
  solver_options.cpp
  sim3_ceres.cpp
  sim3_pose_graph.cpp
  sim3_ransac.cpp
  edge_information.cpp
  global_mapper.cpp
  trajectory_assembly.cpp
  submap_joining.cpp
  submap_joiner.cpp
)
target_link_libraries(srslam_global PUBLIC srslam_common Ceres::ceres)
