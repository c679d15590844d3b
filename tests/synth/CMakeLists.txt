flyvo_add_test(test_synth SOURCES test_render.cpp test_sequence.cpp test_camera.cpp test_rover.cpp
  LIBS flyvo::synth flyvo::alloc_counter flyvo::opencv_core flyvo::opencv_imgcodecs flyvo::opencv_features2d
  LABELS unit)
# The CLI tests run the real binary.
flyvo_test_runs_binary(test_synth flyvo-synth FLYVO_SYNTH_EXE)
