# The library users link (find_package(srslam) → srslam::srslam): one shared object whose only
# public header is <srslam/system.hpp>. Everything else is linked in statically and hidden, so
# the consumer sees neither our symbols nor our compile flags (-march=native).
add_library(srslam_system SHARED system.cpp)
add_library(srslam::srslam ALIAS srslam_system)
set_target_properties(srslam_system PROPERTIES OUTPUT_NAME srslam EXPORT_NAME srslam
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
target_include_directories(srslam_system PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(srslam_system PUBLIC Eigen3::Eigen opencv_core PRIVATE srslam_apps)
target_link_options(srslam_system PRIVATE -Wl,--exclude-libs,ALL)
# system.cpp's own template instances (Eigen's, the json's) stay inside too: only what
# SRSLAM_API marks is exported.
set_target_properties(srslam_system PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

install(TARGETS srslam_system EXPORT srslamTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/srslam DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT srslamTargets NAMESPACE srslam:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/srslam)
configure_package_config_file(srslamConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/srslamConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/srslam)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/srslamConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/srslamConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/srslamConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/srslam)
