flyvo_add_test(test_core SOURCES test_se3.cpp LIBS flyvo::core LABELS unit)
