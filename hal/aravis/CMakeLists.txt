# Aravis (GigE Vision / USB3 Vision) backend; only built when pkg-config finds aravis-0.8.
if(TARGET PkgConfig::ARAVIS)
  add_library(flyvo_hal_aravis STATIC aravis_camera.cpp aravis_device.cpp aravis_stream.cpp aravis_reconnect.cpp)
  add_library(flyvo::hal_aravis ALIAS flyvo_hal_aravis)
  flyvo_module_headers(flyvo_hal_aravis hal/aravis)
  target_link_libraries(flyvo_hal_aravis PUBLIC flyvo::core flyvo::hal_common PRIVATE PkgConfig::ARAVIS flyvo::options)
endif()
