flyvo_add_test(test_initializer
  SOURCES test_initializer.cpp
  LIBS flyvo::initializer flyvo::synth flyvo::opencv_imgcodecs
  LABELS unit)
