# flyvo on a live V4L2 camera (a USB or MIPI global-shutter module) looking down, sending
# ODOMETRY to the flight controller's companion link. Paths: ${NAME} is an environment
# variable; relative paths are relative to this file's folder.
camera:
  backend: v4l2
  device: /dev/video0
  calibration: camera.yaml
  pixel_format: gray8
  fps: 70
  buffer_count: 6
  exposure_us: 0     # the device's auto exposure
threads:
  camera: {fifo_priority: 80, cpu: 1}
  tracker: {fifo_priority: 70, cpu: 2}
  mapper: {cpu: 3}
  output: {fifo_priority: 60, cpu: 1}
outputs:
  trajectory: ${HOME}/flyvo_trajectory.tum
  mavlink:
    enabled: true
    address: 127.0.0.1
    port: 14540
    system_id: 1
    T_frd_cam: {translation: [0.05, 0, 0.02], rpy_deg: [0, 0, 90]}
