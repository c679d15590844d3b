add_executable(bench_camera bench_camera.cpp)
target_link_libraries(bench_camera PRIVATE flyvo::camera flyvo::test_support benchmark::benchmark flyvo::options)
