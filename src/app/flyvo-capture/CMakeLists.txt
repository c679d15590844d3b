# flyvo-capture: list cameras, record a live sequence to an EuRoC/ASL folder.
add_executable(flyvo-capture main.cpp)
target_link_libraries(flyvo-capture PRIVATE flyvo::app_cli flyvo::hal_v4l2 flyvo::io flyvo::camera flyvo::core Threads::Threads flyvo::options)
if(TARGET PkgConfig::ARAVIS)  # the same condition hal/aravis builds under (it is configured later)
  target_link_libraries(flyvo-capture PRIVATE flyvo::hal_aravis)
  target_compile_definitions(flyvo-capture PRIVATE FLYVO_CAPTURE_WITH_ARAVIS)
endif()
