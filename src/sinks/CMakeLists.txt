# flyvo::sinks: the pose sinks of the pipeline's output thread (TUM log, MAVLink over UDP).
# Kept out of flyvo::output so the pipeline can link flyvo::output without a cycle; only the
# pipeline's message types (pipeline.h) are used, whose headers need OpenCV's include path.
add_library(flyvo_sinks STATIC pose_sinks.cpp)
add_library(flyvo::sinks ALIAS flyvo_sinks)
target_link_libraries(flyvo_sinks PUBLIC flyvo::core flyvo::output flyvo::opencv_core PRIVATE flyvo::options)
