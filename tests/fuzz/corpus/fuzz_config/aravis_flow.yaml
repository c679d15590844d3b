camera: {backend: aravis, fps: 70, pixel_format: gray16, calibration: camera.yaml}
outputs:
  mavlink: {enabled: true, world_frame: enu, T_frd_cam: {translation: [0, 0, 0], rpy_deg: [180, 0, 90]}}
