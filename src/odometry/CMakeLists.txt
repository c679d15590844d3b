# Initialiser + tracker + what to do after a loss: the VO as one object.
add_library(flyvo_odometry STATIC odometry.cpp)
add_library(flyvo::odometry ALIAS flyvo_odometry)
flyvo_module_headers(flyvo_odometry odometry)
target_link_libraries(flyvo_odometry
  PUBLIC flyvo::core flyvo::camera flyvo::config flyvo::geometry flyvo::frontend flyvo::initializer flyvo::mapping
  PRIVATE flyvo::options)
