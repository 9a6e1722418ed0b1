# The Python module `srslam`, built whenever pybind11 (Debian's pybind11-dev) is found.
# The system's interpreter (Debian's python3 and python3-numpy), not one a user's PATH puts first.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG QUIET)
set(SRSLAM_PYTHON_INSTALL_DIR "lib/python3/dist-packages" CACHE STRING
  "Where the Python module is installed, relative to the prefix")
if(pybind11_FOUND AND Python3_FOUND)
  pybind11_add_module(srslam_python srslam_module.cpp)
  set_target_properties(srslam_python PROPERTIES OUTPUT_NAME srslam
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
  target_link_libraries(srslam_python PRIVATE srslam_system)
  # The installed module finds the installed libsrslam wherever the prefix is.
  file(RELATIVE_PATH lib_from_module /${SRSLAM_PYTHON_INSTALL_DIR} /${CMAKE_INSTALL_LIBDIR})
  set_target_properties(srslam_python PROPERTIES INSTALL_RPATH "$ORIGIN/${lib_from_module}")
  install(TARGETS srslam_python LIBRARY DESTINATION ${SRSLAM_PYTHON_INSTALL_DIR})
  # For the tests (tests/CMakeLists.txt), which live in another directory scope.
  set(SRSLAM_PYTHON_MODULE_DIR ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "")
  set(SRSLAM_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} CACHE INTERNAL "")
else()
  message(STATUS "pybind11 not found: the Python module is not built (scripts/setup installs pybind11-dev)")
endif()
