# The per-pixel kernels: the scalar reference on every target, and one SIMD path chosen by the
# target processor (the cross toolchains set CMAKE_SYSTEM_PROCESSOR); FLYVO_SIMD=scalar forces
# the portable path.
set(FLYVO_SIMD "auto" CACHE STRING "SIMD path of the vision kernels: auto, sse2, neon or scalar")
set_property(CACHE FLYVO_SIMD PROPERTY STRINGS auto sse2 neon scalar)
set(_simd ${FLYVO_SIMD})
if(_simd STREQUAL "auto")
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
    set(_simd sse2)
  elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
    set(_simd neon)
  else()
    set(_simd scalar)
  endif()
endif()
if(NOT _simd MATCHES "^(sse2|neon|scalar)$")
  message(FATAL_ERROR "FLYVO_SIMD must be auto, sse2, neon or scalar, not '${FLYVO_SIMD}'")
endif()

add_library(flyvo_vision STATIC pyramid.cpp fast.cpp patch.cpp undistort.cpp kernels_reference.cpp
                                kernels_${_simd}.cpp camera_f.cpp feature_align.cpp)
add_library(flyvo::vision ALIAS flyvo_vision)
flyvo_module_headers(flyvo_vision vision)
target_link_libraries(flyvo_vision PUBLIC flyvo::core flyvo::camera flyvo::geometry PRIVATE flyvo::options)
