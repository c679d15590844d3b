# The built-in dataset end to end: flyvo-synth's output read back by the EuRoC reader.
# COST: three renders by flyvo-synth, some 100 s under qemu.
flyvo_add_test(test_synth_dataset SOURCES test_synth_dataset.cpp
  LIBS flyvo::synth flyvo::replay LABELS pipeline COST 100)
flyvo_test_runs_binary(test_synth_dataset flyvo-synth FLYVO_SYNTH_EXE)
