add_executable(bench_replay bench_replay.cpp)
target_link_libraries(bench_replay PRIVATE flyvo::replay flyvo::io flyvo::test_support benchmark::benchmark flyvo::options)
