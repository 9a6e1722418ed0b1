# The global layer, one library per concern (SPARSE_NORMAL_CHOLESKY through SuiteSparse):
#   graph → joining, loops → mapper; refine (offline bundle adjustment) on its own
add_subdirectory(graph)
add_subdirectory(joining)
add_subdirectory(loops)
add_subdirectory(mapper)
add_subdirectory(refine)

# Everything of the global layer, for the apps and the tests.
add_library(srslam_global INTERFACE)
target_link_libraries(srslam_global INTERFACE srslam_mapper srslam_refine)
