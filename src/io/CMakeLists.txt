# flyvo::io: trajectory files (TUM, EuRoC csv, KITTI, UZH VAMR) and the EuRoC/ASL folder writer.
add_library(flyvo_io STATIC text_parse.cpp trajectory_io.cpp euroc_writer.cpp)
add_library(flyvo::io ALIAS flyvo_io)
flyvo_module_headers(flyvo_io io)
target_link_libraries(flyvo_io PUBLIC flyvo::core flyvo::camera flyvo::geometry PRIVATE flyvo::opencv_imgcodecs flyvo::opencv_core flyvo::options)
