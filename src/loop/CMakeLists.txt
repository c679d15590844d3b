# flyvo::loop: loop closure. The detector (BoW query, islands, temporal consistency) and its
# Sim(3) verification (3-D-3-D RANSAC with Eigen::umeyama), and the loop closer that turns
# accepted loops into the published correction T_world_odom.
add_library(flyvo_loop STATIC loop_store.cpp sim3_verify.cpp loop_detector.cpp loop_closure.cpp)
add_library(flyvo::loop ALIAS flyvo_loop)
flyvo_module_headers(flyvo_loop loop)
target_link_libraries(flyvo_loop
  PUBLIC flyvo::core flyvo::camera flyvo::config flyvo::geometry flyvo::reloc
  PRIVATE flyvo::options)
