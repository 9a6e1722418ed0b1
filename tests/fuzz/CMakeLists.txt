# libFuzzer targets (SRSLAM_FUZZ=ON, clang only). Our libraries are built with coverage
# instrumentation and ASan+UBSan (top-level CMakeLists.txt); each target adds libFuzzer's main.
# scripts/fuzz builds and runs them; the seed corpora are in corpus/<name> next to this file.
function(srslam_fuzzer name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE srslam_datasets)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

srslam_fuzzer(fuzz_calibration)
srslam_fuzzer(fuzz_config)
srslam_fuzzer(fuzz_trajectory)
srslam_fuzzer(fuzz_dataset)
srslam_fuzzer(fuzz_submap)

# The submap seeds are binary and versioned, so this build's writer makes them.
add_executable(make_submap_seeds make_submap_seeds.cpp)
target_link_libraries(make_submap_seeds PRIVATE srslam_common)
