# flyvo::loop: loop closure. The keyframe pose graph (Sim(3) nodes, odometry and loop edges,
# solved with Ceres on the loop thread) and the correction it hands to the other threads; the
# loop detector (BoW query, islands, temporal consistency) and its Sim(3) verification
# (3-D-3-D RANSAC with Eigen::umeyama); the loop closer that ties them together.
add_library(flyvo_loop STATIC pose_graph.cpp pose_graph_solver.cpp loop_store.cpp sim3_verify.cpp loop_detector.cpp
                       loop_closure.cpp)
add_library(flyvo::loop ALIAS flyvo_loop)
flyvo_module_headers(flyvo_loop loop)
target_link_libraries(flyvo_loop
  PUBLIC flyvo::core flyvo::camera flyvo::config flyvo::geometry flyvo::reloc
  PRIVATE Ceres::ceres flyvo::options)
