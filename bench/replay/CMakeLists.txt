add_executable(bench_replay bench_replay.cpp)
target_link_libraries(bench_replay PRIVATE flyvo::replay flyvo::io benchmark::benchmark flyvo::options)
target_compile_definitions(bench_replay PRIVATE FLYVO_DEFAULT_DATA_DIR="${FLYVO_DATA_DIR}")
