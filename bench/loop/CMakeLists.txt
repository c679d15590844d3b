add_executable(bench_pose_graph bench_pose_graph.cpp)
target_link_libraries(bench_pose_graph PRIVATE flyvo::loop flyvo::test_support benchmark::benchmark flyvo::options)
# drift_chain.h: the synthetic drifting flight the pose graph's tests solve, so both measure the same.
target_include_directories(bench_pose_graph PRIVATE ${PROJECT_SOURCE_DIR}/tests/loop)

# Loop detection and Sim(3) verification per keyframe, on the rendered revisit laps the
# relocaliser's tests use (tests/reloc/reloc_map_util.h).
add_executable(bench_loop_detector bench_loop_detector.cpp)
target_link_libraries(bench_loop_detector PRIVATE flyvo::loop flyvo::reloc flyvo::synth flyvo::opencv_core
                                                  flyvo::opencv_features2d flyvo::test_support benchmark::benchmark
                                                  flyvo::options)
target_include_directories(bench_loop_detector PRIVATE ${PROJECT_SOURCE_DIR}/tests/reloc)
target_compile_definitions(bench_loop_detector PRIVATE
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")
