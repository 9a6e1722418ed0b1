# The four filters behind one interface, and the state operations every filter does on a
# feature (start in inverse depth, convert to XYZ, delete).
add_library(srslam_filter
  unscented_core.cpp
  unscented_filter.cpp
  ukf.cpp
  srukf_dense.cpp
  srukf.cpp
  ekf.cpp
  filter_factory.cpp
  feature_initialisation.cpp
  feature_deletion.cpp
  feature_conversion.cpp
)
target_link_libraries(srslam_filter PUBLIC srslam_models srslam_sqrt OpenMP::OpenMP_CXX)
