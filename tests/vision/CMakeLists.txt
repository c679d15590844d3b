flyvo_add_test(test_vision SOURCES test_vision.cpp LIBS flyvo::vision LABELS unit)
