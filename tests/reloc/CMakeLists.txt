# Unit tests of the relocalisation blocks (synthetic data; the allocation counter proves the
# transform and the database allocate nothing).
flyvo_add_test(test_reloc
  SOURCES test_vocabulary.cpp test_keyframe_database.cpp test_orb.cpp test_pnp_verify.cpp
  LIBS flyvo::reloc flyvo::alloc_counter flyvo::opencv_core flyvo::opencv_imgproc
  LABELS unit)

# Place recognition on real (EuRoC) and rendered imagery with the shipped vocabulary.
flyvo_add_test(test_reloc_data
  SOURCES test_reloc_data.cpp
  LIBS flyvo::reloc flyvo::synth flyvo::opencv_core flyvo::opencv_imgcodecs
  LABELS data)
target_compile_definitions(test_reloc_data PRIVATE
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")

# The trainer CLI runs as a real binary.
flyvo_add_test(test_vocab_cli SOURCES test_vocab_cli.cpp LIBS flyvo::reloc flyvo::opencv_core LABELS data)
flyvo_test_runs_binary(test_vocab_cli flyvo-vocab FLYVO_VOCAB_EXE)
target_compile_definitions(test_vocab_cli PRIVATE
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")

# The relocaliser end to end on rendered terrain (kidnaps, unmapped terrain, bad input); COST:
# its unmapped-terrain test is one of the longest under qemu.
flyvo_add_test(test_relocaliser
  SOURCES test_relocaliser.cpp
  LIBS flyvo::reloc flyvo::synth flyvo::alloc_counter flyvo::opencv_core flyvo::opencv_features2d
  LABELS pipeline COST 250)
target_compile_definitions(test_relocaliser PRIVATE
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin"
  FLYVO_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}")

# Kidnap recovery through the real odometry on a short rendered loop (about 40 s CPU on x86,
# the longest single test under qemu: COST makes ctest start it first).
flyvo_add_test(test_kidnap_odometry
  SOURCES test_kidnap_odometry.cpp
  LIBS flyvo::reloc flyvo::odometry flyvo::eval flyvo::synth
  LABELS pipeline COST 1000)
target_compile_definitions(test_kidnap_odometry PRIVATE
  FLYVO_VOCAB_FILE="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")
