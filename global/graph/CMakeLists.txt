# The Sim(3) pose graph in Ceres: the manifold and residuals, the solver settings, the solve,
# and the world trajectory assembled from submap bases.
add_library(srslam_graph
  solver_options.cpp
  sim3_ceres.cpp
  sim3_pose_graph.cpp
  trajectory_assembly.cpp
)
target_link_libraries(srslam_graph PUBLIC srslam_common Ceres::ceres)
