# flyvo::output: what leaves the VO. The pose message and sink interface (pose_sink.h), the
# pipeline's sinks (TUM log, MAVLink over UDP), MAVLink v2 framing and the UDP socket.
add_library(flyvo_output STATIC pose_sink.cpp pose_sinks.cpp mavlink.cpp udp_sender.cpp)
add_library(flyvo::output ALIAS flyvo_output)
flyvo_module_headers(flyvo_output output)
target_link_libraries(flyvo_output PUBLIC flyvo::core flyvo::geometry PRIVATE flyvo::options)
