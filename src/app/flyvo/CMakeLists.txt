# The onboard binary `flyvo` and its YAML configuration (a library, so tests can call it).
add_library(flyvo_app_config STATIC config.cpp)
add_library(flyvo::app_config ALIAS flyvo_app_config)
target_include_directories(flyvo_app_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flyvo_app_config
  PUBLIC flyvo::core flyvo::pipeline flyvo::frontend flyvo::odometry flyvo::initializer flyvo::mapping flyvo::opencv_core
  PRIVATE flyvo::config_yaml flyvo::options)
# ${FLYVO_DATA_DIR} in a config falls back to the build's data folder.
target_compile_definitions(flyvo_app_config PRIVATE FLYVO_DEFAULT_DATA_DIR="${FLYVO_DATA_DIR}")

add_executable(flyvo main.cpp)
target_link_libraries(flyvo PRIVATE flyvo::app_cli flyvo::app_config flyvo::pipeline flyvo::synth flyvo::replay
                                    flyvo::hal_v4l2 flyvo::camera flyvo::output flyvo::options)
# Checked on the imported package, defined before src/ (hal/ with flyvo::hal_aravis comes after).
if(TARGET PkgConfig::ARAVIS)
  target_link_libraries(flyvo PRIVATE flyvo::hal_aravis)
  target_compile_definitions(flyvo PRIVATE FLYVO_HAVE_ARAVIS=1)
endif()
