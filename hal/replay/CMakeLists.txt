# flyvo::replay: dataset readers (EuRoC/ASL, TUM, KITTI, image list, UZH VAMR) and the replay
# camera backend behind flyvo::hal::Camera.
add_library(flyvo_replay STATIC dataset.cpp dataset_reader.cpp dataset_layouts.cpp replay_camera.cpp)
add_library(flyvo::replay ALIAS flyvo_replay)
flyvo_module_headers(flyvo_replay hal/replay)
target_link_libraries(flyvo_replay
  PUBLIC flyvo::core flyvo::camera flyvo::geometry flyvo::hal_common flyvo::io
  PRIVATE flyvo::opencv_imgcodecs flyvo::opencv_core flyvo::options)
