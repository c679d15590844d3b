# The onboard binary: its configuration (every kind of bad input has a test that checks the
# message) and the binary itself end to end.
flyvo_add_test(test_app_config SOURCES test_app_config.cpp LIBS flyvo::app_config LABELS unit)
target_compile_definitions(test_app_config PRIVATE
  FLYVO_APP_CONFIG_DIR="${PROJECT_SOURCE_DIR}/src/app/flyvo/configs")

# End to end: the real binary on live synthetic flights (SIGINT, MAVLink through node-mavlink).
# Not SERIAL: no check depends on the delivery rate (a frame rendered late goes out at once,
# and the clocks in the tests are hang guards), and run alone at the end they left one core
# idle for some 6 minutes under qemu. COST starts them early there (MAVLink 177 s, SIGINT and
# SIGTERM 96 s each under qemu).
flyvo_add_test(test_app_binary SOURCES test_flyvo_binary.cpp
  LIBS flyvo::app_config flyvo::io flyvo::output flyvo::mavlink_decoder_client LABELS integration COST 180)
add_dependencies(test_app_binary flyvo)
target_compile_definitions(test_app_binary PRIVATE FLYVO_BINARY="$<TARGET_FILE:flyvo>")
target_link_libraries(test_app_binary PRIVATE flyvo::test_binary_command)  # the emulator prefix

# The binary on the Aravis backend against the GigE Vision simulator, in a network namespace of
# the test's own (the helpers live with the Aravis backend's tests).
if(TARGET flyvo::hal_aravis)
  flyvo_add_test(test_app_aravis SERIAL SOURCES test_flyvo_aravis.cpp LIBS flyvo::io LABELS integration)
  target_include_directories(test_app_aravis PRIVATE ${PROJECT_SOURCE_DIR}/tests/hal_aravis)
  add_dependencies(test_app_aravis flyvo)
  target_compile_definitions(test_app_aravis PRIVATE FLYVO_BINARY="$<TARGET_FILE:flyvo>")
  target_link_libraries(test_app_aravis PRIVATE flyvo::test_binary_command)
endif()

# flyvo and flyvo-replay on one YAML file: the same effective values for every key both use.
flyvo_add_test(test_app_config_shared SOURCES test_config_shared.cpp LABELS unit)
flyvo_test_runs_binary(test_app_config_shared flyvo FLYVO_EXE)
flyvo_test_runs_binary(test_app_config_shared flyvo-replay FLYVO_REPLAY_EXE)

# Bad input fed to the binaries as a user would: one clear message and exit code 2, never an
# abort; --out, corrupt and black images as documented.
flyvo_add_test(test_app_bad_input SOURCES test_bad_input.cpp LIBS flyvo::opencv_core flyvo::opencv_imgcodecs
  LABELS integration)
flyvo_test_runs_binary(test_app_bad_input flyvo FLYVO_EXE)
flyvo_test_runs_binary(test_app_bad_input flyvo-replay FLYVO_REPLAY_EXE)
flyvo_test_runs_binary(test_app_bad_input flyvo-vocab FLYVO_VOCAB_EXE)
# The printed memory budget against the binary's peak resident memory on a rendered survey.
flyvo_add_test(test_app_memory SOURCES test_flyvo_memory.cpp LABELS integration)
flyvo_test_runs_binary(test_app_memory flyvo-synth FLYVO_SYNTH_EXE)
add_dependencies(test_app_memory flyvo)
target_compile_definitions(test_app_memory PRIVATE FLYVO_BINARY="$<TARGET_FILE:flyvo>"
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")
target_link_libraries(test_app_memory PRIVATE flyvo::test_binary_command)
