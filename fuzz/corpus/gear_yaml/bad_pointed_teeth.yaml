addendum_diameter_mm: 10
teeth: 6
pressure_angle_deg: 34.9
profile_shift: 1.5
