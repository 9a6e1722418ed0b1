# Offline refinement of a finished run (srslam refine): keyframes, a bundle adjustment over
# them (SPARSE_SCHUR through SuiteSparse) and every frame's pose from the refined landmarks.
add_library(srslam_refine
  keyframe_selection.cpp
  bundle_adjustment.cpp
)
target_link_libraries(srslam_refine PUBLIC srslam_common Ceres::ceres)
