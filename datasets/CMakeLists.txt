add_library(srslam_datasets
  dataset_io.cpp
  euroc_source.cpp
  frame_source.cpp
  image_folder_source.cpp
  image_sequence_source.cpp
  tum_source.cpp
  video_source.cpp
  synthetic_paths.cpp
  synthetic_world.cpp
  visibility.cpp
  texture_bank.cpp
  render_world.cpp
  render_dataset.cpp
  mp4_writer.cpp
)
target_link_libraries(srslam_datasets PUBLIC srslam_common)
