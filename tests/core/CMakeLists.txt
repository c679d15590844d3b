flyvo_add_test(test_core SOURCES test_se3.cpp test_sim3.cpp test_file.cpp LIBS flyvo::core flyvo::geometry LABELS unit)
# Real-time building blocks; the allocation counter proves the hot paths allocate nothing.
flyvo_add_test(test_core_rt
  SOURCES test_spsc_ring.cpp test_perf.cpp test_alloc_counter.cpp test_seqlock.cpp
  LIBS flyvo::core flyvo::alloc_counter
  LABELS unit)
