add_library(flyvo_core STATIC status.cpp perf.cpp file.cpp)
add_library(flyvo::core ALIAS flyvo_core)
flyvo_module_headers(flyvo_core core)
target_link_libraries(flyvo_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE flyvo::options)
