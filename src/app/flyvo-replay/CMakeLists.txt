add_executable(flyvo-replay main.cpp args.cpp session.cpp replay_loop.cpp report.cpp depth_source.cpp
                            loop_tap.cpp loop_report.cpp)
# flyvo::app_config: the same YAML configuration flyvo reads.
target_link_libraries(flyvo-replay PRIVATE flyvo::app_cli flyvo::app_config flyvo::odometry flyvo::reloc flyvo::loop flyvo::replay
                                           flyvo::eval flyvo::io flyvo::camera
                                           flyvo::opencv_core flyvo::opencv_imgcodecs
                                           flyvo::options)
# The shipped vocabulary, for relocalisation by default in a build tree (--vocabulary overrides).
target_compile_definitions(flyvo-replay PRIVATE FLYVO_DEFAULT_VOCAB="${PROJECT_SOURCE_DIR}/data/vocab/flyvo_terrain_k10l5.bin")
