add_executable(flyvo-synth main.cpp)
target_link_libraries(flyvo-synth PRIVATE flyvo::synth flyvo::options)
