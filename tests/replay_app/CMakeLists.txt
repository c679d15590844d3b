# Runs the flyvo-replay binary end to end on sequences rendered by the synth library.
# COST: the renders and the monocular run take minutes under qemu.
flyvo_add_test(test_replay_app SOURCES test_replay_app.cpp LIBS flyvo::synth LABELS pipeline COST 150)
flyvo_test_runs_binary(test_replay_app flyvo-replay FLYVO_REPLAY_EXE)
target_compile_definitions(test_replay_app PRIVATE FLYVO_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}")
