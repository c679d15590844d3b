# flyvo::reloc: ORB features (flyvo's own, no cv::ORB), the binary vocabulary tree (training,
# transform, file), the keyframe database (inverted index, islands), PnP-RANSAC verification of
# candidates, the relocaliser that ties them together, and the relocaliser behind the mapper's
# RelocaliserPort (map_relocaliser.h: so the mapping stage's interface is part of reloc's).
add_library(flyvo_reloc STATIC orb.cpp vocabulary.cpp vocabulary_io.cpp keyframe_database.cpp pnp_verify.cpp
                        relocaliser.cpp map_relocaliser.cpp)
add_library(flyvo::reloc ALIAS flyvo_reloc)
flyvo_module_headers(flyvo_reloc reloc)
target_link_libraries(flyvo_reloc
  PUBLIC flyvo::core flyvo::camera flyvo::geometry flyvo::mapping
  PRIVATE flyvo::vision flyvo::frontend flyvo::opencv_core flyvo::opencv_calib3d
          flyvo::options)
