# A stereo pair's right camera in flow style, without distortion_model (plumb_bob by default):
# R and P describe its rectified image and are only checked for their shape.
image_width: 1280
image_height: 720
camera_matrix: {rows: 3, cols: 3, data: [1.0e+03, 0.0, 6.395e+02, 0.0, 1.0e+03, 3.595e+02, 0.0, 0.0, 1.0]}
distortion_coefficients: {rows: 5, cols: 1, data: [-0.25, 0.0625, 0.0, -1.0e-3, 0.0]}
rectification_matrix: {rows: 3, cols: 3, data: [0.9999, 0.01, -0.005, -0.01, 0.9999, 0.002, 0.005, -0.002, 0.9999]}
projection_matrix: {rows: 3, cols: 4, data: [980.0, 0.0, 640.0, -117.6, 0.0, 980.0, 360.0, 0.0, 0.0, 0.0, 1.0, 0.0]}
roi: {x_offset: 0, y_offset: 0, width: 1280, height: 720, do_rectify: true}
