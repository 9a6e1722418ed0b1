include(GoogleTest)

# One test executable per module under test; gtest_discover_tests registers each TEST with ctest.
# Labels: every unit test matches `ctest -L unit`; those labelled unit_sanitize also run under
# ASan + UBSan (scripts/sanitize, `ctest -L sanitize`, target sanitize_tests). Left out there,
# because the sanitized build runs about three times slower: the long lockstep-identity runs and
# the world generator, whose code the shorter filter, feature and dataset tests also reach.
set(SRSLAM_NOT_SANITIZED test_filter_identity test_filter_lifecycle_identity test_synthetic_world
                         test_run_resume test_fault_injection test_bad_input test_frame_faults test_video_resume
                         test_batch test_system test_localise)
add_custom_target(sanitize_tests)
add_dependencies(sanitize_tests srslam)  # test_cli runs the executable
function(srslam_test name)
  add_executable(${name} ${name}.cpp ${ARGN})
  target_link_libraries(${name} PRIVATE srslam_apps GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE SRSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             SRSLAM_BINARY="$<TARGET_FILE:srslam>")
  if(name IN_LIST SRSLAM_NOT_SANITIZED)
    set(label unit)
  else()
    set(label unit_sanitize)
    add_dependencies(sanitize_tests ${name})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${label})
endfunction()

srslam_test(test_geometry)
srslam_test(test_camera)
srslam_test(test_calibration_io)
srslam_test(test_trajectory_metrics)
srslam_test(test_synthetic_world)
srslam_test(test_dataset_io)
srslam_test(test_config)
srslam_test(test_cli)
add_dependencies(test_cli srslam)  # runs the built executable
srslam_test(test_filter_identity)
srslam_test(test_models)
srslam_test(test_filter_properties)
srslam_test(test_bench_command)
srslam_test(test_factor_algebra)
srslam_test(test_feature_lifecycle)

# Kernel benchmarks (Google Benchmark): built with the tests, run by hand, never by ctest.
add_executable(bench_local_kernels benchmarks/bench_local_kernels.cpp)
target_link_libraries(bench_local_kernels PRIVATE srslam_local benchmark::benchmark)
srslam_test(test_filter_lifecycle_identity)
srslam_test(test_feature_conversion)
srslam_test(test_filter_recovery)
srslam_test(test_submap_io)
srslam_test(test_submap_consistency)
srslam_test(test_threaded_pipeline)
srslam_test(test_global_pose_graph)
add_executable(bench_global benchmarks/bench_global.cpp)
target_link_libraries(bench_global PRIVATE srslam_global benchmark::benchmark)
srslam_test(test_chi_squared)
srslam_test(test_map_management)
srslam_test(test_scene_depth)
srslam_test(test_nees_experiment)
srslam_test(test_global_mapper)
srslam_test(test_submap_builder)
srslam_test(test_submap_resume)
srslam_test(test_run_resume)
srslam_test(test_fault_injection)
add_dependencies(test_run_resume srslam)  # runs and kills the built executable

# End-to-end regression on synthetic loops: minutes, not seconds, so a label of its own.
add_executable(test_run_regression test_run_regression.cpp)
target_link_libraries(test_run_regression PRIVATE srslam_apps GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_run_regression DISCOVERY_TIMEOUT 60 PROPERTIES LABELS regression TIMEOUT 900)
# The 100 000-frame soak: a few minutes, with the regression runs.
add_executable(test_soak test_soak.cpp)
target_link_libraries(test_soak PRIVATE srslam_apps GTest::gtest GTest::gtest_main)
target_compile_definitions(test_soak PRIVATE SRSLAM_BINARY="$<TARGET_FILE:srslam>")
add_dependencies(test_soak srslam)
gtest_discover_tests(test_soak DISCOVERY_TIMEOUT 60 PROPERTIES LABELS regression TIMEOUT 1200)
add_executable(test_rendered_loop test_rendered_loop.cpp)
target_link_libraries(test_rendered_loop PRIVATE srslam_apps GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_rendered_loop DISCOVERY_TIMEOUT 60 PROPERTIES LABELS regression TIMEOUT 900)
srslam_test(test_active_search)
srslam_test(test_frame_source)
srslam_test(test_feature_detection)
srslam_test(test_patch_warp)
srslam_test(test_one_point_ransac)
srslam_test(test_video_front_end)
srslam_test(test_viz_output)
srslam_test(test_file_storage_open)
srslam_test(test_submap_joining)
srslam_test(test_bundle_adjustment)
srslam_test(test_joining_matches_single_filter)
srslam_test(test_submap_matches_reanchored_filter)
srslam_test(test_render_world)
# The catalogue of bad input and the frame faults of a video run: they
# run the built executable on small rendered loops.
srslam_test(test_bad_input)
add_dependencies(test_bad_input srslam)
srslam_test(test_frame_faults)
add_dependencies(test_frame_faults srslam)
add_dependencies(test_viz_output srslam)  # runs srslam run --viz
srslam_test(test_refine)
add_dependencies(test_refine srslam)  # the cached render is made by the executable
srslam_test(test_video_resume)
srslam_test(test_batch)
add_dependencies(test_batch srslam)  # scripts/batch runs the executable
add_dependencies(test_video_resume srslam)  # runs and kills srslam run
# The library's API, linked as a user links it (the shared libsrslam), with the internal
# libraries for the oracles (srslam run, the metrics, the frame sources).
srslam_test(test_system)
target_link_libraries(test_system PRIVATE srslam_system)
add_dependencies(test_system srslam)
srslam_test(test_localise)
foreach(t test_bad_input test_frame_faults test_viz_output test_refine test_video_resume test_system test_localise)  # tests/support/render_cache.hpp
  target_compile_definitions(${t} PRIVATE SRSLAM_TEST_CACHE="${CMAKE_CURRENT_BINARY_DIR}/render_cache")
endforeach()
srslam_test(test_appearance_loops)
# There and back on lab_wall: a real sequence built in the test, 25–40 s.
add_executable(test_there_and_back test_there_and_back.cpp)
target_link_libraries(test_there_and_back PRIVATE srslam_apps GTest::gtest GTest::gtest_main)
target_compile_definitions(test_there_and_back PRIVATE SRSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                       SRSLAM_BINARY="$<TARGET_FILE:srslam>")
add_dependencies(test_there_and_back srslam)
gtest_discover_tests(test_there_and_back DISCOVERY_TIMEOUT 60 PROPERTIES LABELS regression TIMEOUT 300)


# The Python module, under the system's python3 (apps/python).
if(TARGET srslam_python)
  add_test(NAME Python.SrslamModule
           COMMAND ${SRSLAM_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_srslam_module.py)
  set_tests_properties(Python.SrslamModule PROPERTIES LABELS unit TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${SRSLAM_PYTHON_MODULE_DIR};SRSLAM_BINARY=$<TARGET_FILE:srslam>")
  add_dependencies(test_system srslam_python)
endif()

# The installed package: cmake --install, the example consumer against it, the installed module.
add_test(NAME Install.ConsumerBuildsAgainstTheInstalledPackage
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                 $<TARGET_FILE:srslam> ${SRSLAM_PYTHON_EXECUTABLE})
set_tests_properties(Install.ConsumerBuildsAgainstTheInstalledPackage PROPERTIES LABELS unit TIMEOUT 600)
