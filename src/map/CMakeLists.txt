add_library(flyvo_map STATIC map.cpp)
add_library(flyvo::map ALIAS flyvo_map)
target_link_libraries(flyvo_map PUBLIC flyvo::core flyvo::vision PRIVATE flyvo::options)
