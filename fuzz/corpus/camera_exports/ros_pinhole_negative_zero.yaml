image_width: 4
image_height: 3
camera_name: "caméra \"0\"\t"
camera_matrix:
  rows: 3
  cols: 3
  data: [+5.0, 0.0, -0.0, 0.0, 5e0, 1.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, -0.0, 0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [5, 0, 0, 0, 0, 5, 1.5, 0, 0, 0, 1, 0]
