add_library(srslam_common
  so3.cpp
  se3.cpp
  sim3.cpp
  camera.cpp
  calibration_io.cpp
  kalibr_camchain.cpp
  trajectory_io.cpp
  text_table.cpp
  atomic_file.cpp
  submap_io.cpp
  config.cpp
  file_storage_open.cpp
  alignment.cpp
  trajectory_metrics.cpp
  chi_squared.cpp
  map_ply.cpp
  numeric_runtime.cpp
  appearance_index.cpp
)
target_link_libraries(srslam_common PUBLIC srslam_options Eigen3::Eigen ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_link_libraries(srslam_common PRIVATE yaml-cpp)
target_include_directories(srslam_common SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
