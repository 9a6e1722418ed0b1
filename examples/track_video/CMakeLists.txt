# A program that uses an installed srslam:
#   cmake -S examples/track_video -B build-example -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build-example
cmake_minimum_required(VERSION 3.22)
project(track_video LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(srslam REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core videoio)  # to read the video; srslam needs only core

add_executable(track_video track_video.cpp)
target_link_libraries(track_video PRIVATE srslam::srslam opencv_videoio)
