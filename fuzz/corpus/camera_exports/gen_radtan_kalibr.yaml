# Kalibr camchain, written by circlemetry 0.1.0
cam0:
  camera_model: pinhole
  intrinsics: [400.0, 400.0, 159.5, 119.5]
  distortion_model: radtan
  distortion_coeffs: [-0.09, 0.07, -5.0e-04, -5.0e-04]
  resolution: [320, 240]
  rostopic: "/left/image_raw"
  cam_overlaps: []
