flyvo_add_test(test_mapping
  SOURCES test_depth_filter.cpp
  LIBS flyvo::mapping flyvo::vision flyvo::synth flyvo::alloc_counter
  LABELS unit)
target_compile_definitions(test_mapping PRIVATE FLYVO_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}")
