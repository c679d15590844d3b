# libFuzzer harnesses, one per input parser (preset "fuzz": clang, ASan + UBSan, FLYVO_FUZZ=ON).
# Each harness gets two ctest tests: <name>.corpus runs every seed in corpus/<name>/ once, and
# <name>.fuzz fuzzes from them for FLYVO_FUZZ_SECONDS (new inputs go to the build folder, never
# into the source tree). scripts/fuzz.sh fuzzes each one for longer.
if(NOT FLYVO_FUZZ)
  return()
endif()

set(FLYVO_FUZZ_SECONDS 20 CACHE STRING "How long each harness's ctest <name>.fuzz fuzzes")

function(flyvo_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} flyvo::options)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set(found ${CMAKE_CURRENT_BINARY_DIR}/found/${name})
  add_test(NAME ${name}.corpus COMMAND ${name} -runs=0 ${corpus})
  add_test(NAME ${name}.fuzz
           COMMAND bash -c "mkdir -p \"$1\" && exec \"$0\" -max_total_time=${FLYVO_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \"$1\" \"$2\""
                   $<TARGET_FILE:${name}> ${found} ${corpus})
  set_tests_properties(${name}.corpus ${name}.fuzz PROPERTIES LABELS fuzz ENVIRONMENT "TMPDIR=${CMAKE_CURRENT_BINARY_DIR}")
endfunction()

flyvo_add_fuzzer(fuzz_dataset LIBS flyvo::replay flyvo::opencv_imgcodecs flyvo::opencv_core)
flyvo_add_fuzzer(fuzz_calibration LIBS flyvo::camera)
flyvo_add_fuzzer(fuzz_config LIBS flyvo::app_config)
flyvo_add_fuzzer(fuzz_vocabulary LIBS flyvo::reloc)
flyvo_add_fuzzer(fuzz_trajectory LIBS flyvo::io)
flyvo_add_fuzzer(fuzz_mavlink LIBS flyvo::output)
