add_executable(flyvo-replay main.cpp)
target_link_libraries(flyvo-replay PRIVATE flyvo::odometry flyvo::replay flyvo::eval flyvo::io flyvo::camera
                                           flyvo::opencv_core flyvo::opencv_imgcodecs
                                           flyvo::options)
