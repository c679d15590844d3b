# The pose graph on a synthetic drifting flight (drift_chain.h, shared with its benchmark).
flyvo_add_test(test_loop_graph SOURCES test_pose_graph.cpp LIBS flyvo::loop flyvo::alloc_counter LABELS unit)
