add_executable(bench_reloc bench_reloc.cpp)
target_link_libraries(bench_reloc PRIVATE flyvo::reloc flyvo::synth flyvo::opencv_core flyvo::opencv_imgcodecs
                                          flyvo::opencv_features2d flyvo::test_support benchmark::benchmark
                                          flyvo::options)
# reloc_map_util.h: the rendered map the relocaliser test uses, shared so both measure the same.
target_include_directories(bench_reloc PRIVATE ${PROJECT_SOURCE_DIR}/tests/reloc)
target_compile_definitions(bench_reloc PRIVATE
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")
