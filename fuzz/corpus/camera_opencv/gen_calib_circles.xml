<?xml version="1.0"?>
<opencv_storage>
<image_width>320</image_width>
<image_height>240</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    3.9986943269033685e+02 0. 1.5941662168855564e+02 0.
    3.9987526547240884e+02 1.1945378549704633e+02 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -8.9301873895016051e-02 5.2518729851810296e-02
    -5.5514619686442403e-04 -5.1821645581381426e-04
    1.3503885657364742e-01</data></distortion_coefficients>
<avg_reprojection_error>6.6128163594053446e-03</avg_reprojection_error>
<lens_model>opencv5</lens_model>
</opencv_storage>
