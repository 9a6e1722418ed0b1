add_library(srslam_datasets
  dataset_io.cpp
  synthetic_paths.cpp
  synthetic_world.cpp
  visibility.cpp
)
target_link_libraries(srslam_datasets PUBLIC srslam_common)
