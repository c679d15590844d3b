# The pose graph on a synthetic drifting flight (drift_chain.h, shared with its benchmark).
flyvo_add_test(test_loop_graph SOURCES test_pose_graph.cpp LIBS flyvo::loop flyvo::alloc_counter LABELS unit)
# The loop detector on rendered terrain (the relocaliser tests' map helpers, tests/reloc).
flyvo_add_test(test_loop_detector
  SOURCES test_loop_detector.cpp
  LIBS flyvo::loop flyvo::reloc flyvo::synth flyvo::alloc_counter flyvo::opencv_core flyvo::opencv_features2d
  LABELS pipeline)
target_include_directories(test_loop_detector PRIVATE ${PROJECT_SOURCE_DIR}/tests/reloc)
target_compile_definitions(test_loop_detector PRIVATE
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")
