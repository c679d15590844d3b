flyvo_add_test(test_vision SOURCES test_vision.cpp LIBS flyvo::vision flyvo::synth LABELS unit)
flyvo_add_test(test_vision_kernels SOURCES test_kernels.cpp LIBS flyvo::vision flyvo::opencv_imgcodecs LABELS unit)
flyvo_add_test(test_vision_feature_align SOURCES test_feature_align.cpp LIBS flyvo::vision flyvo::synth LABELS unit)
