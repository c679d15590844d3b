add_executable(bench_depth_filter bench_depth_filter.cpp)
target_link_libraries(bench_depth_filter PRIVATE flyvo::mapping flyvo::vision flyvo::synth flyvo::test_support benchmark::benchmark flyvo::options)
