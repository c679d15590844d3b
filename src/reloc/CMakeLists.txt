# flyvo::reloc: ORB features (flyvo's own, no cv::ORB), the binary vocabulary tree (training, transform, file), the
# keyframe database (inverted index, islands), PnP-RANSAC verification of candidates and the
# relocaliser that ties them together.
add_library(flyvo_reloc STATIC orb.cpp vocabulary.cpp vocabulary_io.cpp keyframe_database.cpp pnp_verify.cpp
                        relocaliser.cpp)
add_library(flyvo::reloc ALIAS flyvo_reloc)
target_link_libraries(flyvo_reloc
  PUBLIC flyvo::core flyvo::config flyvo::camera
  PRIVATE flyvo::vision flyvo::frontend flyvo::opencv_core flyvo::opencv_calib3d
          flyvo::options)

# The relocaliser behind the mapper's RelocaliserPort (links the mapping stage's interface).
add_library(flyvo_map_relocaliser STATIC map_relocaliser.cpp)
add_library(flyvo::map_relocaliser ALIAS flyvo_map_relocaliser)
target_link_libraries(flyvo_map_relocaliser PUBLIC flyvo::reloc flyvo::mapping PRIVATE flyvo::options)
