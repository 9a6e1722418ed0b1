# The submap-joining problem: every submap's exported information as one factor over its
# bases, link velocities and landmarks.
add_library(srslam_joining
  submap_joining.cpp
)
target_link_libraries(srslam_joining PUBLIC srslam_graph)
