add_library(srslam_local
  rank_one_update.cpp
  rank_m_downdate.cpp
  upper_factor.cpp
  sigma_points.cpp
  motion_model.cpp
  measurement_model.cpp
  unscented_core.cpp
  unscented_filter.cpp
  ukf.cpp
  srukf_dense.cpp
  srukf.cpp
  ekf.cpp
  filter_factory.cpp
  feature_initialisation.cpp
  feature_deletion.cpp
)
target_link_libraries(srslam_local PUBLIC srslam_common OpenMP::OpenMP_CXX)
