# Two-view initialiser (KLT tracks, homography / essential matrix, triangulation). OpenCV is
# private: the public header holds its state behind a pointer.
add_library(flyvo_initializer STATIC initializer.cpp two_view.cpp)
add_library(flyvo::initializer ALIAS flyvo_initializer)
flyvo_module_headers(flyvo_initializer initializer)
target_link_libraries(flyvo_initializer
  PUBLIC flyvo::core flyvo::camera flyvo::config flyvo::geometry
  PRIVATE flyvo::opencv_core flyvo::opencv_imgproc flyvo::opencv_features2d flyvo::opencv_calib3d
          flyvo::opencv_video flyvo::options)
