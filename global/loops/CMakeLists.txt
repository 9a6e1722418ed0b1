# Loop verification: Sim(3) RANSAC over matched landmarks.
add_library(srslam_loops
  sim3_ransac.cpp
)
target_link_libraries(srslam_loops PUBLIC srslam_common)
