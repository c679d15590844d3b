# Every suite here reads the shared recorded datasets (FLYVO_DATA_DIR), hence the label.
set(_replay_libs flyvo::replay flyvo::io flyvo::camera flyvo::opencv_imgcodecs flyvo::opencv_core)
flyvo_add_test(test_replay_datasets SOURCES test_datasets.cpp LIBS ${_replay_libs} LABELS data)
flyvo_add_test(test_replay_bad_input SOURCES test_bad_input.cpp LIBS ${_replay_libs} LABELS data)
flyvo_add_test(test_replay_camera SOURCES test_replay_camera.cpp LIBS ${_replay_libs} LABELS data)
flyvo_add_test(test_replay_roundtrip SOURCES test_roundtrip.cpp LIBS ${_replay_libs} LABELS data)
