# The SVO front end. initializer.cpp in this folder belongs to flyvo_initializer (defined in src/mapping/).
add_library(flyvo_frontend STATIC sparse_image_align.cpp feature_align.cpp pose_optimizer.cpp reprojector.cpp
                                  tracker.cpp tracker_mapper.cpp)
add_library(flyvo::frontend ALIAS flyvo_frontend)
target_link_libraries(flyvo_frontend PUBLIC flyvo::core flyvo::vision flyvo::map flyvo::mapping PRIVATE flyvo::options)

# Initialiser + tracker + what to do after a loss: the VO as one object.
add_library(flyvo_odometry STATIC odometry.cpp)
add_library(flyvo::odometry ALIAS flyvo_odometry)
target_link_libraries(flyvo_odometry PUBLIC flyvo::frontend flyvo::initializer PRIVATE flyvo::options)
