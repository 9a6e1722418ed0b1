# The video front end: corners, warped patches, active search in the predicted ellipses,
# ORB descriptors for recall and appearance loops.
add_library(srslam_frontend
  active_search.cpp
  feature_detection.cpp
  patch_warp.cpp
  orb_appearance.cpp
  map_localiser.cpp
  video_front_end.cpp
)
target_link_libraries(srslam_frontend PUBLIC srslam_submap)
