# COST: under qemu the first of these renders the shared flight (some 200 s on both cores).
# SERIAL: the threaded flights (tracker, mapper, loop and output threads on a 2-core machine) lose
# track when another test takes a core, as the mapper then keeps fewer keyframes.
flyvo_add_test(test_pipeline SERIAL SOURCES test_pipeline.cpp
               LIBS flyvo::pipeline flyvo::synth flyvo::eval flyvo::output flyvo::alloc_counter flyvo::mavlink_decoder_client
               LABELS pipeline COST 220)
target_compile_definitions(test_pipeline PRIVATE FLYVO_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}"
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")
flyvo_add_test(test_memory_budget SOURCES test_memory_budget.cpp
               LIBS flyvo::pipeline flyvo::frontend flyvo::mapping flyvo::map flyvo::vision flyvo::alloc_counter
               LABELS unit)
