# Finds flyvo's dependencies from Debian's packages (see scripts/setup.sh).
find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Ceres: the loop closer's pose graph (flyvo::loop).
find_package(Ceres REQUIRED)

# OpenCV: Debian only ships OpenCVConfig.cmake in the full libopencv-dev, which pulls in VTK
# and Qt. We install just the -dev parts we use and locate them by hand; a full install (or a
# sysroot that has OpenCVConfig.cmake) is used when present.
set(FLYVO_OPENCV_MODULES core imgproc imgcodecs calib3d features2d video flann)
find_package(OpenCV 4 QUIET CONFIG COMPONENTS ${FLYVO_OPENCV_MODULES})
if(OpenCV_FOUND)
  foreach(m ${FLYVO_OPENCV_MODULES})
    add_library(flyvo::opencv_${m} ALIAS opencv_${m})
  endforeach()
else()
  find_path(FLYVO_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  foreach(m ${FLYVO_OPENCV_MODULES})
    find_library(FLYVO_OPENCV_${m}_LIB opencv_${m} REQUIRED)
    add_library(flyvo_opencv_${m} UNKNOWN IMPORTED)
    set_target_properties(flyvo_opencv_${m} PROPERTIES
      IMPORTED_LOCATION ${FLYVO_OPENCV_${m}_LIB}
      INTERFACE_INCLUDE_DIRECTORIES ${FLYVO_OPENCV_INCLUDE_DIR})
    add_library(flyvo::opencv_${m} ALIAS flyvo_opencv_${m})
  endforeach()
  message(STATUS "OpenCV: parts found in ${FLYVO_OPENCV_INCLUDE_DIR}")
endif()

# yaml-cpp 0.7 exports a bare `yaml-cpp` target; give it the project's namespace.
find_package(yaml-cpp REQUIRED)
add_library(flyvo_yaml INTERFACE)
target_link_libraries(flyvo_yaml INTERFACE yaml-cpp)
add_library(flyvo::yaml ALIAS flyvo_yaml)

if(FLYVO_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(FLYVO_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(NOT benchmark_FOUND)
    message(STATUS "Google Benchmark not found: bench/ is skipped")
  endif()
endif()

find_package(PkgConfig REQUIRED)
if(FLYVO_WITH_ARAVIS)
  pkg_check_modules(ARAVIS IMPORTED_TARGET aravis-0.8)
  if(NOT ARAVIS_FOUND)
    message(WARNING "aravis-0.8 not found: the Aravis backend is not built (run scripts/setup.sh)")
  endif()
endif()
