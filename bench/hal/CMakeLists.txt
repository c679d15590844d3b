# HAL microbenchmarks; the V4L2 one drives the fake device from tests/hal_v4l2.
add_executable(bench_hal bench_hal.cpp ${PROJECT_SOURCE_DIR}/tests/hal_v4l2/fake_v4l2_device.cpp)
target_include_directories(bench_hal PRIVATE ${PROJECT_SOURCE_DIR}/tests/hal_v4l2)
target_link_libraries(bench_hal PRIVATE flyvo::hal_v4l2 flyvo::hal_common flyvo::test_support benchmark::benchmark flyvo::options)

# 70 Hz delivery from Aravis's GigE Vision simulator over loopback, in a network namespace of
# the bench's own (needs root or CAP_SYS_ADMIN, like tests/hal_aravis).
if(TARGET flyvo::hal_aravis)
  add_executable(bench_aravis_gv bench_aravis_gv.cpp)
  target_include_directories(bench_aravis_gv PRIVATE ${PROJECT_SOURCE_DIR}/tests/hal_aravis)
  target_link_libraries(bench_aravis_gv PRIVATE flyvo::hal_aravis flyvo::hal_common flyvo::core benchmark::benchmark
                                                flyvo::options)

  # The rate flyvo-capture records from the same simulator (the real binary, end to end).
  if(TARGET flyvo-capture)
    add_executable(bench_capture_rate bench_capture_rate.cpp)
    target_include_directories(bench_capture_rate PRIVATE ${PROJECT_SOURCE_DIR}/tests/hal_aravis)
    target_link_libraries(bench_capture_rate PRIVATE flyvo::io benchmark::benchmark flyvo::options)
    target_compile_definitions(bench_capture_rate PRIVATE FLYVO_CAPTURE_BIN="$<TARGET_FILE:flyvo-capture>")
    add_dependencies(bench_capture_rate flyvo-capture)
  endif()
endif()
