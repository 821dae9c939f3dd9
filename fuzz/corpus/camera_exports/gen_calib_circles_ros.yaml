# ROS camera_info (camera_calibration_parsers), written by circlemetry 0.1.0
# calibration: method iterate rms_px 0.0066128163594053446
image_width: 320
image_height: 240
camera_name: "camera"
camera_matrix:
  rows: 3
  cols: 3
  data: [399.86943269033685, 0.0, 159.41662168855564, 0.0, 399.87526547240884, 119.45378549704633, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.08930187389501605, 0.052518729851810296, -0.000555146196864424, -0.0005182164558138143, 0.13503885657364742]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [399.86943269033685, 0.0, 159.41662168855564, 0.0, 0.0, 399.87526547240884, 119.45378549704633, 0.0, 0.0, 0.0, 1.0, 0.0]
