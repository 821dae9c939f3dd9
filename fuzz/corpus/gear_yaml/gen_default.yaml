# The paper's part: addendum diameter 188.8 mm, module 1.6, 116 teeth, 20° pressure angle, with
# an upper end-face boss that hides teeth when the axis tilts (Fig. 3(b)).
addendum_diameter_mm: 188.8
teeth: 116
pressure_angle_deg: 20.0
face_width_mm: 20.0
tip_chamfer_mm: 0.0
boss_diameter_mm: 180.0
boss_height_mm: 12.0
targets:
  - {name: smr_a, radius_mm: 19.05}
  - {name: smr_b, radius_mm: 19.05}
  - {name: smr_c, radius_mm: 6.35}
