# The SVO front end: sparse image alignment, reprojection with feature alignment, pose
# refinement and the tracker that runs them.
add_library(flyvo_frontend STATIC sparse_image_align.cpp pose_optimizer.cpp reprojector.cpp tracker.cpp tracker_mapper.cpp planar_ground.cpp)
add_library(flyvo::frontend ALIAS flyvo_frontend)
flyvo_module_headers(flyvo_frontend frontend)
target_link_libraries(flyvo_frontend PUBLIC flyvo::core flyvo::camera flyvo::config flyvo::geometry flyvo::vision flyvo::map flyvo::mapping PRIVATE flyvo::options)
