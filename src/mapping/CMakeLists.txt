# Mapping back end: the depth filter (seeds, epipolar search, Gaussian x Beta update).
add_library(flyvo_mapping STATIC seed.cpp epipolar_search.cpp depth_filter.cpp mapper.cpp)
add_library(flyvo::mapping ALIAS flyvo_mapping)
flyvo_module_headers(flyvo_mapping mapping)
# Its headers use vision's camera and pyramid types, so vision is part of its interface.
target_link_libraries(flyvo_mapping PUBLIC flyvo::core flyvo::camera flyvo::config flyvo::geometry flyvo::vision PRIVATE flyvo::options)
