# flyvo::reloc: ORB features (flyvo's own, no cv::ORB), the binary vocabulary tree (training, transform, file), the
# keyframe database (inverted index, islands), and the relocaliser: its keyframe store, PnP
# (pnp.cpp, the one place OpenCV is called), verifier, guided matcher and photometric refiner.
add_library(flyvo_reloc STATIC orb.cpp orb_detect.cpp orb_describe.cpp vocabulary.cpp vocabulary_io.cpp keyframe_database.cpp pnp.cpp
                        keyframe_store.cpp guided_matcher.cpp photometric_refiner.cpp verifier.cpp relocaliser.cpp)
add_library(flyvo::reloc ALIAS flyvo_reloc)
target_link_libraries(flyvo_reloc
  PUBLIC flyvo::core flyvo::camera
  PRIVATE flyvo::vision flyvo::opencv_core flyvo::opencv_calib3d
          flyvo::options)

# The relocaliser behind the mapper's RelocaliserPort (links the mapping stage's interface).
add_library(flyvo_map_relocaliser STATIC map_relocaliser.cpp)
add_library(flyvo::map_relocaliser ALIAS flyvo_map_relocaliser)
target_link_libraries(flyvo_map_relocaliser PUBLIC flyvo::reloc flyvo::mapping PRIVATE flyvo::options)
