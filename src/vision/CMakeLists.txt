add_library(flyvo_vision STATIC pyramid.cpp fast.cpp patch.cpp undistort.cpp kernels.cpp camera_f.cpp feature_align.cpp)
add_library(flyvo::vision ALIAS flyvo_vision)
target_link_libraries(flyvo_vision PUBLIC flyvo::core flyvo::camera PRIVATE flyvo::options)
