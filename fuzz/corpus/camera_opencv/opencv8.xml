<?xml version="1.0"?>
<opencv_storage>
<image_width>9216</image_width>
<image_height>7000</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    27890. 0. 4607.5 0. 27890. 3499.5 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>8</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -0.09 0.07 -5e-4 -5e-4 0.045 1e-3 -2e-3 0.5</data></distortion_coefficients>
</opencv_storage>
