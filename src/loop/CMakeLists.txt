# flyvo::loop: the keyframe pose graph (Sim(3) nodes, odometry and loop edges, solved with
# Ceres on the loop thread) and the correction it hands to the other threads.
add_library(flyvo_loop STATIC pose_graph.cpp pose_graph_solver.cpp)
add_library(flyvo::loop ALIAS flyvo_loop)
flyvo_module_headers(flyvo_loop loop)
target_link_libraries(flyvo_loop
  PUBLIC flyvo::core flyvo::config flyvo::geometry
  PRIVATE Ceres::ceres flyvo::options)
