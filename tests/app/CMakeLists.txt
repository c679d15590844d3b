# The onboard binary: its configuration (every kind of bad input has a test that checks the
# message) and, once the pipeline exists, the binary itself end to end.
flyvo_add_test(test_app_config SOURCES test_app_config.cpp LIBS flyvo::app_config LABELS unit)
target_compile_definitions(test_app_config PRIVATE
  FLYVO_APP_CONFIG_DIR="${PROJECT_SOURCE_DIR}/src/app/flyvo/configs")
