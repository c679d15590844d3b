# Compiler flags shared by every flyvo target, through the interface target flyvo::options.
add_library(flyvo_options INTERFACE)
add_library(flyvo::options ALIAS flyvo_options)

target_compile_options(flyvo_options INTERFACE -Wall -Wextra -Wshadow -Wdouble-promotion)
# The FAST nine-arc table (src/vision/kernels_simd.h) is computed at compile time over every
# 16-bit mask: more evaluation steps than clang allows by default (GCC has no such limit).
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  target_compile_options(flyvo_options INTERFACE -fconstexpr-steps=100000000)
endif()
if(FLYVO_WERROR)
  target_compile_options(flyvo_options INTERFACE -Werror)
endif()

if(FLYVO_SANITIZE)
  target_compile_options(flyvo_options INTERFACE -fsanitize=${FLYVO_SANITIZE} -fno-omit-frame-pointer
                                                 -fno-sanitize-recover=all)
  target_link_options(flyvo_options INTERFACE -fsanitize=${FLYVO_SANITIZE})
  # Lets a test shrink a workload that is too slow under a sanitizer (never its thresholds).
  target_compile_definitions(flyvo_options INTERFACE FLYVO_SANITIZED=1)
endif()

if(FLYVO_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FLYVO_FUZZ needs clang (libFuzzer); use the fuzz preset")
  endif()
  target_compile_options(flyvo_options INTERFACE -fsanitize=fuzzer-no-link)
endif()

if(FLYVO_CPU)
  set(_cpu_file ${CMAKE_CURRENT_LIST_DIR}/../toolchains/cpu/${FLYVO_CPU}.cmake)
  if(NOT EXISTS ${_cpu_file})
    message(FATAL_ERROR "FLYVO_CPU=${FLYVO_CPU}: no flag file ${_cpu_file}")
  endif()
  include(${_cpu_file})
  target_compile_options(flyvo_options INTERFACE ${FLYVO_CPU_FLAGS})
endif()

# A sysroot's include folders are the cross compiler's implicit ones. CMake reads them from the
# compiler's -v output, but under ccache with base_dir that output names the sysroot relative to
# a scratch folder, so they are missed; GTest's imported <sysroot>/usr/include then becomes an
# -isystem ahead of the compiler's own glibc headers and breaks <mutex> and friends.
if(CMAKE_SYSROOT)
  foreach(_lang C CXX)
    list(APPEND CMAKE_${_lang}_IMPLICIT_INCLUDE_DIRECTORIES ${CMAKE_SYSROOT}/usr/include)
    if(CMAKE_LIBRARY_ARCHITECTURE)
      list(APPEND CMAKE_${_lang}_IMPLICIT_INCLUDE_DIRECTORIES ${CMAKE_SYSROOT}/usr/include/${CMAKE_LIBRARY_ARCHITECTURE})
    endif()
  endforeach()
endif()

# Debug builds fill Eigen matrices with NaN so a matrix read before it is written shows up.
target_compile_definitions(flyvo_options INTERFACE $<$<CONFIG:Debug>:EIGEN_INITIALIZE_MATRICES_BY_NAN>)

# flyvo_add_test(name [SERIAL] SOURCES a.cpp ... LIBS x y [LABELS l1 l2] [COST seconds])
# One gtest executable, registered with ctest test by test, with tests/support linked in.
# FLYVO_DATA_DIR reaches it as an environment variable so a test can be pointed at another copy
# of the data without a rebuild.
# SERIAL runs its tests with nothing else in parallel (for tests that measure delivery rates).
# COST (about the seconds a test takes under qemu) makes a parallel ctest start the long tests
# first, so that one does not run alone at the end; a clean clone has no CTestCostData yet.
function(flyvo_add_test name)
  cmake_parse_arguments(ARG "SERIAL" "COST" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} flyvo::test_support GTest::gtest GTest::gtest_main
                                        flyvo::options)
  # Under qemu a test may use a smaller workload (FLYVO_UNDER_EMULATION=1), never a weaker
  # assertion; each such test says why its property does not depend on the size.
  if(CMAKE_CROSSCOMPILING_EMULATOR)
    target_compile_definitions(${name} PRIVATE FLYVO_UNDER_EMULATION=1)
  endif()
  # PROPERTIES is a flat key/value list, so a list of labels must keep its separators escaped.
  string(REPLACE ";" "\\;" labels "${ARG_LABELS}")
  set(extra)
  if(ARG_SERIAL)
    set(extra RUN_SERIAL TRUE)
  endif()
  if(ARG_COST)
    list(APPEND extra COST ${ARG_COST})
  endif()
  gtest_discover_tests(${name}
    PROPERTIES ENVIRONMENT "FLYVO_DATA_DIR=${FLYVO_DATA_DIR}" LABELS "${labels}" ${extra}
    DISCOVERY_TIMEOUT 60)
endfunction()

# flyvo_test_runs_binary(test exe DEFINE): the test starts flyvo's binary `exe`. It is built
# first, its path reaches the test as the string macro DEFINE, and the test builds the command
# with flyvo::testsupport::binaryCommand(DEFINE) (tests/support/binary_command.h), which puts
# the cross-compiling emulator in front when there is one.
function(flyvo_test_runs_binary test exe define)
  add_dependencies(${test} ${exe})
  target_compile_definitions(${test} PRIVATE ${define}="$<TARGET_FILE:${exe}>")
  target_link_libraries(${test} PRIVATE flyvo::test_binary_command)
endfunction()

# Every stage is a folder with its own CMakeLists.txt; a parent adds whichever exist, in name
# order. Targets may link to targets of a later folder: CMake resolves names at generate time.
macro(flyvo_add_subfolders)
  file(GLOB _flyvo_children LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}
       ${CMAKE_CURRENT_SOURCE_DIR}/*)
  list(SORT _flyvo_children)
  foreach(_child ${_flyvo_children})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_child}/CMakeLists.txt)
      add_subdirectory(${_child})
    endif()
  endforeach()
endmacro()
