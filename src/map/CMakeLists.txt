add_library(flyvo_map STATIC map.cpp)
add_library(flyvo::map ALIAS flyvo_map)
flyvo_module_headers(flyvo_map map)
target_link_libraries(flyvo_map PUBLIC flyvo::core flyvo::geometry flyvo::vision PRIVATE flyvo::options)
