add_executable(bench_pose_graph bench_pose_graph.cpp)
target_link_libraries(bench_pose_graph PRIVATE flyvo::loop flyvo::test_support benchmark::benchmark flyvo::options)
# drift_chain.h: the synthetic drifting flight the pose graph's tests solve, so both measure the same.
target_include_directories(bench_pose_graph PRIVATE ${PROJECT_SOURCE_DIR}/tests/loop)
