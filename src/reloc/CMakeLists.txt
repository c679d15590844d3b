# flyvo::reloc: ORB descriptors, the binary vocabulary tree (training, transform, file), the
# keyframe database (inverted index, islands) and PnP-RANSAC verification of candidates.
add_library(flyvo_reloc STATIC orb.cpp vocabulary.cpp vocabulary_io.cpp keyframe_database.cpp pnp_verify.cpp)
add_library(flyvo::reloc ALIAS flyvo_reloc)
target_link_libraries(flyvo_reloc
  PUBLIC flyvo::core flyvo::camera
  PRIVATE flyvo::opencv_core flyvo::opencv_features2d flyvo::opencv_calib3d flyvo::options)
