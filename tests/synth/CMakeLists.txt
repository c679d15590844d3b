flyvo_add_test(test_synth SOURCES test_render.cpp test_sequence.cpp test_camera.cpp
  LIBS flyvo::synth flyvo::alloc_counter flyvo::opencv_core flyvo::opencv_imgcodecs flyvo::opencv_features2d
  LABELS unit)
# The CLI tests run the real binary.
add_dependencies(test_synth flyvo-synth)
target_compile_definitions(test_synth PRIVATE FLYVO_SYNTH_EXE="$<TARGET_FILE:flyvo-synth>")
