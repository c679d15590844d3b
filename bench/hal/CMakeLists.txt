# HAL microbenchmarks; the V4L2 one drives the fake device from tests/hal_v4l2.
add_executable(bench_hal bench_hal.cpp ${PROJECT_SOURCE_DIR}/tests/hal_v4l2/fake_v4l2_device.cpp)
target_include_directories(bench_hal PRIVATE ${PROJECT_SOURCE_DIR}/tests/hal_v4l2)
target_link_libraries(bench_hal PRIVATE flyvo::hal_v4l2 flyvo::hal_common benchmark::benchmark flyvo::options)
