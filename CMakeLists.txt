cmake_minimum_required(VERSION 3.22)
project(srslam VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SRSLAM_NATIVE "Tune for this CPU (-march=native); off for portable binaries" ON)
option(SRSLAM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SRSLAM_BUILD_TESTS "Build the tests" ON)
option(SRSLAM_FUZZ "Build the libFuzzer targets in tests/fuzz (clang; implies SRSLAM_SANITIZE)" OFF)
option(SRSLAM_TSAN "Build with ThreadSanitizer (scripts/tsan: the threaded pipeline's tests)" OFF)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# The internal libraries are linked into the shared libsrslam (apps/system) and the Python module.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d features2d flann highgui)
find_package(Ceres 2.1 REQUIRED)
# The global layer's solver contract is SPARSE_NORMAL_CHOLESKY through SuiteSparse: without it
# Ceres would silently fall back to a dense or Eigen solver, so refuse to configure.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_LIBRARIES Ceres::ceres)
check_cxx_source_compiles("
#include <ceres/ceres.h>
#ifdef CERES_NO_SUITESPARSE
#error no suitesparse
#endif
int main() { return ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ? 0 : 1; }"
  SRSLAM_CERES_HAS_SUITESPARSE)
unset(CMAKE_REQUIRED_LIBRARIES)
if(NOT SRSLAM_CERES_HAS_SUITESPARSE)
  message(FATAL_ERROR "Ceres was built without SuiteSparse; srslam needs SPARSE_NORMAL_CHOLESKY with SUITE_SPARSE (install libceres-dev and libsuitesparse-dev)")
endif()
find_package(OpenMP REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(yaml-cpp REQUIRED)  # Kalibr camchains (common/kalibr_camchain.cpp)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)

# Our warnings apply to our targets only, never to the system headers of Eigen, OpenCV or Ceres.
add_library(srslam_options INTERFACE)
target_compile_options(srslam_options INTERFACE -Wall -Wextra -Wpedantic)
if(SRSLAM_NATIVE)
  target_compile_options(srslam_options INTERFACE -march=native)
  # GCC 12 reports false -Warray-bounds / -Wmaybe-uninitialized inside its own intrinsics
  # headers when Eigen's fixed-size packet code is inlined under AVX (GCC bug 106247, Eigen
  # issue 2506). They name no line of ours; silence exactly those two, only on GCC.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(srslam_options INTERFACE -Wno-array-bounds -Wno-maybe-uninitialized)
  endif()
endif()
if(SRSLAM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SRSLAM_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(SRSLAM_SANITIZE ON)
  # Coverage feedback for libFuzzer in all of our code; the fuzz targets link its main.
  target_compile_options(srslam_options INTERFACE -fsanitize=fuzzer-no-link)
endif()
if(SRSLAM_SANITIZE)
  target_compile_options(srslam_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(srslam_options INTERFACE -fsanitize=address,undefined)
endif()
if(SRSLAM_TSAN)
  if(SRSLAM_SANITIZE)
    message(FATAL_ERROR "SRSLAM_TSAN and SRSLAM_SANITIZE exclude each other: one sanitizer per build folder")
  endif()
  target_compile_options(srslam_options INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(srslam_options INTERFACE -fsanitize=thread)
endif()
target_include_directories(srslam_options INTERFACE ${PROJECT_SOURCE_DIR})

add_subdirectory(common)
add_subdirectory(local)
add_subdirectory(global)
add_subdirectory(datasets)
add_subdirectory(apps)

if(SRSLAM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SRSLAM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
