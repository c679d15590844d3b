add_executable(flyvo-synth main.cpp)
target_link_libraries(flyvo-synth PRIVATE flyvo::app_cli flyvo::synth flyvo::options)
