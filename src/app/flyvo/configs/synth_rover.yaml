# flyvo on the built-in rover: a downward camera 0.5 m over fine soil (flyvo-synth --scenario
# rover), rendered live and paced at 70 Hz, with the planar motion model: the map starts on the
# first frame from the ground plane at the camera's height, so the scale is metric.
# Run: flyvo --config src/app/flyvo/configs/synth_rover.yaml
# Replay a rendered rover: flyvo-replay --dataset DIR --out OUT --config this file.
# Paths: ${NAME} is an environment variable; relative paths are relative to this file's folder.
camera:
  backend: synth
  scenario: rover
  seed: 1
  duration_s: 30
  fps: 70
  paced: true
pipeline:
  frame_slots: 4
  pose_ring: 256
  mapper_slots: 3
  threaded: true
tracker:
  motion_model: planar
  planar:
    # The camera's height over the ground; 0 takes it from the calibration's T_body_cam (the
    # body origin on the ground), as the synthetic rover's is.
    camera_height_m: 0
    # A prior holding the camera's height and tilt (0: off; the rover's terrain tilt makes
    # it cost accuracy, see docs/measurements.md).
    prior_weight: 0
    keyframe_overlap: 0.7
  # New points come from the ground plane, not the depth filter.
  use_depth_filter: false
  min_inliers: 30
  max_features: 150
threads:
  tracker: {fifo_priority: 0, cpu: -1}
outputs:
  trajectory: ${PWD}/flyvo_rover_trajectory.tum
  perf_csv: ${PWD}/flyvo_rover_perf.csv
