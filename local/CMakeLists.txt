# The local layer, one library per concern; each links only the ones below it:
#   sqrt → models → filter → features → submap → frontend
add_subdirectory(sqrt)
add_subdirectory(models)
add_subdirectory(filter)
add_subdirectory(features)
add_subdirectory(submap)
add_subdirectory(frontend)

# Everything of the local layer, for the apps and the tests.
add_library(srslam_local INTERFACE)
target_link_libraries(srslam_local INTERFACE srslam_frontend)
