add_library(flyvo_vision STATIC pyramid.cpp fast.cpp patch.cpp undistort.cpp kernels.cpp camera_f.cpp)
add_library(flyvo::vision ALIAS flyvo_vision)
flyvo_module_headers(flyvo_vision vision)
target_link_libraries(flyvo_vision PUBLIC flyvo::core flyvo::camera flyvo::geometry PRIVATE flyvo::options)
