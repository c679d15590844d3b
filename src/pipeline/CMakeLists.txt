# The real-time pipeline: camera, tracker, mapper and output threads joined by SPSC rings.
add_library(flyvo_pipeline STATIC pipeline.cpp)
add_library(flyvo::pipeline ALIAS flyvo_pipeline)
target_link_libraries(flyvo_pipeline PUBLIC flyvo::config flyvo::odometry flyvo::reloc flyvo::hal_common flyvo::core PRIVATE flyvo::map_relocaliser flyvo::options Threads::Threads)
