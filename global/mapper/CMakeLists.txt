# The global layer's schedule: edges from closed submaps, loop candidates, the pose-graph
# solve at every close, and the joins.
add_library(srslam_mapper
  edge_information.cpp
  global_mapper.cpp
  submap_joiner.cpp
)
target_link_libraries(srslam_mapper PUBLIC srslam_graph srslam_joining srslam_loops)
