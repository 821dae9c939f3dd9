# ROS camera_info (camera_calibration_parsers), written by circlemetry 0.1.0
image_width: 320
image_height: 240
camera_name: "left"
camera_matrix:
  rows: 3
  cols: 3
  data: [400.0, 0.0, 159.5, 0.0, 400.0, 119.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.09, 0.07, -5.0e-04, -5.0e-04, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [400.0, 0.0, 159.5, 0.0, 0.0, 400.0, 119.5, 0.0, 0.0, 0.0, 1.0, 0.0]
