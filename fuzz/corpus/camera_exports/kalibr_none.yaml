cam0:
  camera_model: pinhole
  intrinsics: [600.0, 600.0, 0.0, 239.5]
  distortion_model: none
  distortion_coeffs: []
  resolution: [640, 480]
  rostopic: "/camera/image_raw"
