image_width: 640
image_height: 480
camera_name: fisheye
camera_matrix:
  rows: 3
  cols: 3
  data: [285.0, 0.0, 320.0, 0.0, 285.0, 240.0, 0.0, 0.0, 1.0]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [-0.01, 0.05, -0.05, 0.01]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [285.0, 0.0, 320.0, 0.0, 0.0, 285.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0]
