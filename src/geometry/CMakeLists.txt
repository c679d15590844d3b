# Poses and trajectories (header only): SE3, Sim3 and stamped poses, in namespace flyvo, the
# vocabulary every module shares with core's types.
add_library(flyvo_geometry INTERFACE)
add_library(flyvo::geometry ALIAS flyvo_geometry)
flyvo_module_headers(flyvo_geometry geometry)
target_link_libraries(flyvo_geometry INTERFACE Eigen3::Eigen)
