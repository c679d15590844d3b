add_library(flyvo_camera STATIC camera_model.cpp calibration.cpp presets.cpp)
add_library(flyvo::camera ALIAS flyvo_camera)
flyvo_module_headers(flyvo_camera camera)
target_link_libraries(flyvo_camera PUBLIC flyvo::core flyvo::geometry PRIVATE flyvo::opencv_core flyvo::options)
