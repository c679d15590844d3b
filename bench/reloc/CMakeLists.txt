add_executable(bench_reloc bench_reloc.cpp)
target_link_libraries(bench_reloc PRIVATE flyvo::reloc flyvo::opencv_core flyvo::opencv_imgcodecs
                                          benchmark::benchmark flyvo::options)
target_compile_definitions(bench_reloc PRIVATE
  FLYVO_DEFAULT_DATA_DIR="${FLYVO_DATA_DIR}"
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")
