flyvo_add_test(test_eval_core SOURCES test_eval_core.cpp LIBS flyvo::eval LABELS unit)
flyvo_add_test(test_eval_data SOURCES test_eval_data.cpp LIBS flyvo::eval flyvo::io LABELS accuracy)
flyvo_add_test(test_eval_report SOURCES test_eval_report.cpp
  LIBS flyvo::eval flyvo::opencv_core flyvo::opencv_imgcodecs LABELS unit)

# End-to-end runs of the flyvo-eval binary; it is built first so the test can call it.
flyvo_add_test(test_eval_cli SOURCES test_eval_cli.cpp
  LIBS flyvo::eval flyvo::io flyvo::camera flyvo::opencv_core flyvo::opencv_imgcodecs LABELS integration)
flyvo_test_runs_binary(test_eval_cli flyvo-eval FLYVO_EVAL_EXE)
