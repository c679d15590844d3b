add_library(flyvo_output STATIC mavlink.cpp udp_sender.cpp)
add_library(flyvo::output ALIAS flyvo_output)
target_link_libraries(flyvo_output PUBLIC flyvo::core PRIVATE flyvo::options)
