add_executable(flyvo-eval main.cpp)
target_link_libraries(flyvo-eval PRIVATE flyvo::app_cli flyvo::eval flyvo::io flyvo::camera flyvo::options)
