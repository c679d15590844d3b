# Mapping back end: the depth filter (seeds, epipolar search, Gaussian x Beta update).
add_library(flyvo_mapping STATIC seed.cpp epipolar_search.cpp depth_filter.cpp mapper.cpp)
add_library(flyvo::mapping ALIAS flyvo_mapping)
target_link_libraries(flyvo_mapping PUBLIC flyvo::core flyvo::camera PRIVATE flyvo::vision flyvo::options)

# Two-view initialiser. Its source lives with the front end's stages (src/frontend/) but the
# target is defined here so src/frontend/CMakeLists.txt stays the front end's own.
add_library(flyvo_initializer STATIC ${PROJECT_SOURCE_DIR}/src/frontend/initializer.cpp)
add_library(flyvo::initializer ALIAS flyvo_initializer)
target_link_libraries(flyvo_initializer
  PUBLIC flyvo::core flyvo::camera flyvo::opencv_core
  PRIVATE flyvo::opencv_imgproc flyvo::opencv_features2d flyvo::opencv_calib3d flyvo::opencv_video
          flyvo::options)
