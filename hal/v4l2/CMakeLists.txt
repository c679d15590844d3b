# V4L2 capture backend (mmap streaming) behind the flyvo::hal::Camera interface.
add_library(flyvo_hal_v4l2 STATIC v4l2_camera.cpp v4l2_negotiate.cpp v4l2_buffers.cpp v4l2_formats.cpp v4l2_syscalls.cpp)
add_library(flyvo::hal_v4l2 ALIAS flyvo_hal_v4l2)
flyvo_module_headers(flyvo_hal_v4l2 hal/v4l2)
target_link_libraries(flyvo_hal_v4l2 PUBLIC flyvo::core flyvo::hal_common PRIVATE flyvo::options)
