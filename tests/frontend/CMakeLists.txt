flyvo_add_test(test_frontend_align SOURCES test_sparse_align.cpp LIBS flyvo::frontend flyvo::synth LABELS unit)
flyvo_add_test(test_frontend_pose_map SOURCES test_pose_map.cpp LIBS flyvo::frontend flyvo::synth LABELS unit)
flyvo_add_test(test_frontend_tracker SOURCES test_tracker.cpp LIBS flyvo::frontend flyvo::synth flyvo::alloc_counter LABELS pipeline)
target_compile_definitions(test_frontend_tracker PRIVATE FLYVO_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}")
flyvo_add_test(test_frontend_planar SOURCES test_planar.cpp
  LIBS flyvo::frontend flyvo::odometry flyvo::synth flyvo::alloc_counter LABELS pipeline)
target_compile_definitions(test_frontend_planar PRIVATE FLYVO_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}")
