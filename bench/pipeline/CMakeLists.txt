# The real-time pipeline end to end on a rendered survey held in memory: paced at 70 Hz (live,
# latest frame wins) and lossless at full speed (threaded vs sequential). The test camera is
# tests/pipeline's MemoryCamera, included from there.
add_executable(bench_pipeline bench_pipeline.cpp)
target_include_directories(bench_pipeline PRIVATE ${PROJECT_SOURCE_DIR}/tests/pipeline)
target_link_libraries(bench_pipeline PRIVATE flyvo::pipeline flyvo::synth benchmark::benchmark flyvo::options)
