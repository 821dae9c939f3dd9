# ROS camera_info (camera_calibration_parsers), written by circlemetry 0.1.0
# calibration: method synthetic
image_width: 2304
image_height: 1750
camera_name: "camera"
camera_matrix:
  rows: 3
  cols: 3
  data: [6972.5, 0.0, 1167.125, 0.0, 6972.5, 880.125, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.09, 0.07, -5.0e-04, -5.0e-04, 0.045]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [6972.5, 0.0, 1167.125, 0.0, 0.0, 6972.5, 880.125, 0.0, 0.0, 0.0, 1.0, 0.0]
