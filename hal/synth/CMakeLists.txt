# flyvo::synth: the procedural Mars-analogue terrain, its ray-casting renderer, scenario
# trajectories, the EuRoC sequence writer (flyvo's built-in dataset) and the synthetic
# camera backend (flyvo::synth::SynthCamera).
add_library(flyvo_synth STATIC terrain.cpp renderer.cpp scenario.cpp rover.cpp sequence.cpp synth_camera.cpp)
add_library(flyvo::synth ALIAS flyvo_synth)
flyvo_module_headers(flyvo_synth synth)
target_link_libraries(flyvo_synth
  PUBLIC flyvo::core flyvo::camera flyvo::geometry flyvo::hal_common
  PRIVATE flyvo::io flyvo::opencv_core flyvo::opencv_imgcodecs flyvo::options
          Threads::Threads)
# No fused multiply-add contraction: the terrain must be bit-identical on x86 and ARM.
target_compile_options(flyvo_synth PRIVATE -ffp-contract=off)
