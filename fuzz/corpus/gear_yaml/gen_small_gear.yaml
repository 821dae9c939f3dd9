addendum_diameter_mm: 100.0
teeth: 10
pressure_angle_deg: 20.0
face_width_mm: 10.0
boss_diameter_mm: 60.0
boss_height_mm: 5.0
targets:
  - {name: a, radius_mm: 12.7}
  - {name: b, radius_mm: 12.7}
  - {name: c, radius_mm: 6.35}
