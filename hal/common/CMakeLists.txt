# flyvo::hal_common: the camera interface (flyvo/hal/camera.h) and the helpers the backends
# share: pixel conversion, sequence unwrapping and drop counting, the reconnect back-off, their
# messages, and the pacer that delivers replayed and rendered frames at their recorded rate.
add_library(flyvo_hal_common STATIC pixel_convert.cpp sequence_tracker.cpp backoff.cpp pixel_format.cpp paced_camera.cpp messages.cpp)
add_library(flyvo::hal_common ALIAS flyvo_hal_common)
flyvo_module_headers(flyvo_hal_common hal)
target_link_libraries(flyvo_hal_common PUBLIC flyvo::core flyvo::camera flyvo::geometry PRIVATE flyvo::options)
