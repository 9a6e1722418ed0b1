# The submap-joining problem: every submap's exported information as one factor over its
# bases, link velocities and landmarks.
add_library(srslam_joining
  submap_factor.cpp
  submap_joining_cost.cpp
  submap_joining.cpp
  submap_consistency.cpp
)
target_link_libraries(srslam_joining PUBLIC srslam_graph)
