add_executable(bench_eval bench_eval.cpp)
target_link_libraries(bench_eval PRIVATE flyvo::eval benchmark::benchmark flyvo::options)
