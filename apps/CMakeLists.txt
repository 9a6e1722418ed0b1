# The commands are a library so that tests can call them in-process; main only dispatches.
add_library(srslam_apps
  commands/simulate_command.cpp
  commands/eval_command.cpp
  commands/bench_command.cpp
  commands/nees_command.cpp
  commands/run_command.cpp
  commands/refine_command.cpp
  pipeline/pipeline_config.cpp
  pipeline/global_worker.cpp
  pipeline/progress_bar.cpp
  pipeline/run_inputs.cpp
  pipeline/stop_request.cpp
  pipeline/run_pipeline.cpp
  pipeline/run_outputs.cpp
  pipeline/refine_run.cpp
  pipeline/finished_run.cpp
  pipeline/localise_run.cpp
  pipeline/colmap_model.cpp
  pipeline/submap_consistency_report.cpp
  pipeline/frame_times.cpp
  pipeline/run_manifest.cpp
  pipeline/frame_prefetcher.cpp
  pipeline/video_run_loop.cpp
  pipeline/video_tracker.cpp
  pipeline/tracking_session.cpp
  pipeline/frame_annotation.cpp
  pipeline/viz_sinks.cpp
  experiments/nees_experiment.cpp
  experiments/filter_experiment.cpp
  experiments/bench_world.cpp
  experiments/lockstep_frame.cpp
  plots/gnuplot.cpp
)
target_link_libraries(srslam_apps PUBLIC srslam_common srslam_local srslam_global srslam_datasets CLI11::CLI11
  nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)

add_executable(srslam main.cpp)
target_link_libraries(srslam PRIVATE srslam_apps)
install(TARGETS srslam RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_subdirectory(system)
add_subdirectory(python)
