add_library(srslam_datasets
  dataset_io.cpp
  euroc_source.cpp
  frame_source.cpp
  frame_faults.cpp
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
# FFmpeg's log goes through our callback (video_source.cpp), so its complaints about a damaged
# file become part of one error line instead of lines of their own on stderr.
find_path(SRSLAM_AVUTIL_INCLUDE libavutil/log.h REQUIRED)
find_library(SRSLAM_AVUTIL_LIBRARY avutil REQUIRED)
target_include_directories(srslam_datasets SYSTEM PRIVATE ${SRSLAM_AVUTIL_INCLUDE})
target_link_libraries(srslam_datasets PRIVATE ${SRSLAM_AVUTIL_LIBRARY})
