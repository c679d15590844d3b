flyvo_add_test(test_output SOURCES test_mavlink.cpp
  LIBS flyvo::output flyvo::alloc_counter LABELS unit)

# Cross-check against an independent decoder (node-mavlink); skips itself when Node.js or the
# package is missing (tests/output/mavlink_decoder/install.sh installs the package).
flyvo_add_test(test_output_decoder SOURCES test_mavlink_decoder.cpp
  LIBS flyvo::output LABELS integration)
target_compile_definitions(test_output_decoder PRIVATE
  FLYVO_MAVLINK_DECODER_DIR="${CMAKE_CURRENT_SOURCE_DIR}/mavlink_decoder")
