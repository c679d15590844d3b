add_library(flyvo_core STATIC status.cpp perf.cpp)
add_library(flyvo::core ALIAS flyvo_core)
target_include_directories(flyvo_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(flyvo_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE flyvo::options)
