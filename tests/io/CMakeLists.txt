flyvo_add_test(test_io_trajectory SOURCES test_trajectory_io.cpp LIBS flyvo::io LABELS data)
flyvo_add_test(test_io_euroc_writer SOURCES test_euroc_writer.cpp LIBS flyvo::io LABELS unit)
