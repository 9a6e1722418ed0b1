# Bounded submaps: the builder's life cycle, the hand-off and the information export.
add_library(srslam_submap
  state_blocks.cpp
  handoff.cpp
  information_export.cpp
  submap_builder.cpp
)
target_link_libraries(srslam_submap PUBLIC srslam_features)
