flyvo_add_test(test_mapping
  SOURCES test_depth_filter.cpp
  LIBS flyvo::mapping flyvo::vision flyvo::alloc_counter
  LABELS unit)
