# flyvo on the built-in synthetic flight: the survey lawn-mower over procedural Mars terrain,
# rendered live and paced at 70 Hz, with the TUM log and MAVLink to a local autopilot (PX4 SITL
# listens on 14540). Run: flyvo --config src/app/flyvo/configs/synth_survey.yaml
# Paths: ${NAME} is an environment variable; relative paths are relative to this file's folder.
camera:
  backend: synth
  scenario: survey
  seed: 1
  duration_s: 20
  fps: 70
  paced: true
pipeline:
  frame_slots: 4
  pose_ring: 256
  mapper_slots: 3
  threaded: true
tracker:
  min_inliers: 30
  max_features: 150
initializer:
  # The synthetic camera flies about 7.5 m above the ground: a metric map from the start.
  height_above_ground_m: 7.5
threads:
  tracker: {fifo_priority: 0, cpu: -1}
outputs:
  trajectory: ${PWD}/flyvo_trajectory.tum
  perf_csv: ${PWD}/flyvo_perf.csv
  mavlink:
    enabled: true
    address: 127.0.0.1
    port: 14540
    world_frame: first_camera
    T_frd_cam: {translation: [0.03, 0, 0.05], rpy_deg: [0, 0, 90]}
