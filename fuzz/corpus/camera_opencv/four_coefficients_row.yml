%YAML:1.0
image_width: 1280
image_height: 960
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: f
   data: [ 1000., 0., 639.5, 0., 1000., 479.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 4
   dt: d
   data: [ -0.1, 0.01, 0.001, -0.001 ]
