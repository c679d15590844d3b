# flyvo on a recorded EuRoC/ASL folder, replayed at the recorded rate (20 Hz for EuRoC) as if
# it were the camera. The shared excerpt is 95 frames of a MAV standing still before take-off,
# so expect the initialiser to wait for parallax; it exercises loading and the pipeline.
# Paths: ${NAME} is an environment variable (FLYVO_DATA_DIR falls back to the build's data
# folder); relative paths are relative to this file's folder.
camera:
  backend: replay
  dataset: ${FLYVO_DATA_DIR}/dataset
  paced: true
  speed: 1.0
pipeline:
  threaded: true
outputs:
  trajectory: ${PWD}/flyvo_euroc.tum
  mavlink:
    enabled: false
