add_executable(flyvo-vocab main.cpp)
target_link_libraries(flyvo-vocab PRIVATE flyvo::app_cli flyvo::reloc flyvo::io flyvo::core flyvo::opencv_core flyvo::opencv_imgcodecs flyvo::options)
