# The built-in dataset end to end: flyvo-synth's output read back by the EuRoC reader.
flyvo_add_test(test_synth_dataset SOURCES test_synth_dataset.cpp
  LIBS flyvo::synth flyvo::replay LABELS pipeline)
add_dependencies(test_synth_dataset flyvo-synth)
target_compile_definitions(test_synth_dataset PRIVATE FLYVO_SYNTH_EXE="$<TARGET_FILE:flyvo-synth>")
