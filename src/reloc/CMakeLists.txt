# flyvo::reloc: ORB features (flyvo's own, no cv::ORB), the binary vocabulary tree (training,
# transform, file), the keyframe database (inverted index, islands), and the relocaliser: its
# keyframe store, PnP (pnp.cpp, the one place OpenCV is called), verifier, guided matcher and
# photometric refiner; and the relocaliser behind the mapper's RelocaliserPort
# (map_relocaliser.h: so the mapping stage's interface is part of reloc's).
add_library(flyvo_reloc STATIC orb.cpp orb_detect.cpp orb_describe.cpp vocabulary.cpp vocabulary_io.cpp
                        keyframe_database.cpp pnp.cpp keyframe_store.cpp guided_matcher.cpp
                        photometric_refiner.cpp verifier.cpp relocaliser.cpp map_relocaliser.cpp)
add_library(flyvo::reloc ALIAS flyvo_reloc)
flyvo_module_headers(flyvo_reloc reloc)
target_link_libraries(flyvo_reloc
  PUBLIC flyvo::core flyvo::camera flyvo::config flyvo::geometry flyvo::mapping
  PRIVATE flyvo::vision flyvo::opencv_core flyvo::opencv_calib3d flyvo::options)
