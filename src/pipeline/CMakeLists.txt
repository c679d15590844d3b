# The real-time pipeline: camera, tracker, mapper and output threads joined by SPSC rings.
add_library(flyvo_pipeline STATIC pipeline.cpp memory_budget.cpp loop_stage.cpp)
add_library(flyvo::pipeline ALIAS flyvo_pipeline)
flyvo_module_headers(flyvo_pipeline pipeline)
target_link_libraries(flyvo_pipeline
  PUBLIC flyvo::core flyvo::camera flyvo::config flyvo::hal_common flyvo::odometry flyvo::output flyvo::reloc
         flyvo::loop
  PRIVATE flyvo::mapping flyvo::options Threads::Threads)
