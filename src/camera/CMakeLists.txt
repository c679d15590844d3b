add_library(flyvo_camera STATIC camera_model.cpp calibration.cpp)
add_library(flyvo::camera ALIAS flyvo_camera)
target_link_libraries(flyvo_camera PUBLIC flyvo::core PRIVATE flyvo::opencv_core flyvo::options)
