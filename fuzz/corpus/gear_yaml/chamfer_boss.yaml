addendum_diameter_mm: 188.8
teeth: 116
pressure_angle_deg: 14.5
tip_chamfer_mm: 0.2
boss_diameter_mm: 150
boss_height_mm: 30
