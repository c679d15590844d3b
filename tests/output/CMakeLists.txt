flyvo_add_test(test_output SOURCES test_mavlink.cpp
  LIBS flyvo::output flyvo::alloc_counter LABELS unit)

# Cross-check against an independent decoder (node-mavlink); skips itself when Node.js or the
# package is missing (tests/output/mavlink_decoder/install.sh installs the package).
flyvo_add_test(test_output_decoder SOURCES test_mavlink_decoder.cpp
  LIBS flyvo::output flyvo::mavlink_decoder_client LABELS integration)

# Pose sinks: the TUM log read back by flyvo::io, the MAVLink sink's stream through the same
# independent decoder, compared with the TUM log of the same poses.
flyvo_add_test(test_output_sinks SOURCES test_pose_sinks.cpp
  LIBS flyvo::output flyvo::io flyvo::alloc_counter LABELS unit)
flyvo_add_test(test_output_sinks_decoder SOURCES test_pose_sinks_decoder.cpp
  LIBS flyvo::output flyvo::io flyvo::mavlink_decoder_client LABELS integration)
