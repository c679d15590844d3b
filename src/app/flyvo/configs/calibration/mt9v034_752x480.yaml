%YAML:1.0
---
# flyvo camera calibration (loadCameraYaml): an MT9V034-class global-shutter module at 752x480,
# with EuRoC cam0's intrinsics (the synthetic camera's). Replace it with your camera's.
width: 752
height: 480
camera_model: pinhole
distortion_model: radtan
intrinsics: [ 458.654, 457.296, 367.215, 248.375 ]
distortion_coefficients: [ -0.28340811, 0.07395907, 0.00019359, 1.76187114e-05 ]
rate_hz: 70.
