add_library(flyvo_eval STATIC association.cpp alignment.cpp metrics.cpp report.cpp plot.cpp)
add_library(flyvo::eval ALIAS flyvo_eval)
flyvo_module_headers(flyvo_eval eval)
target_link_libraries(flyvo_eval
  PUBLIC flyvo::core flyvo::geometry Eigen3::Eigen
  PRIVATE flyvo::opencv_core flyvo::opencv_imgproc flyvo::opencv_imgcodecs flyvo::options)
