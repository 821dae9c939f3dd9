# A stereo camchain as Kalibr lays it out (keys sorted), with the transforms a reader ignores.
cam0:
  T_cam_imu:
  - [0.0, -1.0, 0.0, 0.025]
  - [1.0, 0.0, 0.0, -0.0625]
  - [0.0, 0.0, 1.0, 0.0125]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [1]
  camera_model: pinhole
  distortion_coeffs: [-0.28125, 0.0740234375, 0.000193, 1.75e-05]
  distortion_model: radtan
  intrinsics: [458.5, 457.25, 367.125, 248.375]
  resolution: [752, 480]
  rostopic: /stereo/left/image_raw
  timeshift_cam_imu: 0.0015
cam1:
  T_cn_cnm1:
  - [0.99999, 0.0025, 0.0004, -0.11]
  - [-0.0025, 0.9999, 0.014, 0.0004]
  - [-0.0003, -0.014, 0.9999, -0.00085]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [0]
  camera_model: pinhole
  distortion_coeffs: [-0.28375, 0.0745, -0.000105, -3.5e-05]
  distortion_model: radtan
  intrinsics: [457.625, 456.125, 380.0, 255.25]
  resolution: [752, 480]
  rostopic: /stereo/right/image_raw
