add_executable(bench_tracker bench_tracker.cpp)
target_link_libraries(bench_tracker PRIVATE flyvo::frontend flyvo::initializer flyvo::replay flyvo::synth flyvo::test_support
                                            benchmark::benchmark flyvo::options)
