# flyvo::app_cli: the command-line conventions every binary shares (--help, exit code 2 on a bad
# command line, text flags). Only the binaries in src/app link it.
add_library(flyvo_app_cli STATIC cli.cpp)
add_library(flyvo::app_cli ALIAS flyvo_app_cli)
target_include_directories(flyvo_app_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flyvo_app_cli PRIVATE flyvo::options)
