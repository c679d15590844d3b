cmake_minimum_required(VERSION 3.25)
project(flyvo VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(FLYVO_WERROR "Treat warnings as errors (CI)" OFF)
option(FLYVO_BUILD_TESTS "Build the gtest suites" ON)
option(FLYVO_BUILD_BENCH "Build the Google Benchmark suites" ON)
option(FLYVO_WITH_ARAVIS "Build the Aravis (GigE/USB3 Vision) backend" ON)
# libFuzzer harnesses (tests/fuzz): clang only; every target gets the fuzzer's coverage
# instrumentation, the harnesses link libFuzzer's main. Use with FLYVO_SANITIZE (preset "fuzz").
option(FLYVO_FUZZ "Build the libFuzzer harnesses in tests/fuzz (clang)" OFF)
set(FLYVO_SANITIZE "" CACHE STRING "Sanitizers for every target: '', 'address,undefined' or 'thread'")
set(FLYVO_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Recorded datasets (EuRoC, KITTI, UZH) used by tests and benchmarks; never copied into the repo")
# Per-CPU tuning lives in toolchains/cpu/*.cmake; the default is the generic ISA, never -march=native.
set(FLYVO_CPU "" CACHE STRING "CPU flag file from toolchains/cpu (e.g. cortex-a72); empty = generic")

include(FlyvoCompiler)
include(FlyvoDeps)
include(FlyvoModules)

enable_testing()

add_subdirectory(src)
add_subdirectory(hal)
if(FLYVO_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(FLYVO_BUILD_BENCH AND TARGET benchmark::benchmark)
  add_subdirectory(bench)
endif()

# The build graph for scripts/check-layers.py (who owns which headers, who links whom).
flyvo_write_layers(${PROJECT_BINARY_DIR}/layers.txt)
