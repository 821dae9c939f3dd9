image_width: 640
image_height: 480
camera_name: wide_left
camera_matrix:
  rows: 3
  cols: 3
  data: [412.75, 0, 318.25, 0, 413.5, 241.125, 0, 0, 1]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [0.125, -0.0625, 0.0005, -0.00025, 0.01, 0.0625, -0.03125, 0.015625]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [412.75, 0, 318.25, 0, 0, 413.5, 241.125, 0, 0, 0, 1, 0]
binning_x: 0
binning_y: 1
roi:
  x_offset: 0
  y_offset: 0
  width: 0
  height: 0
  do_rectify: false
