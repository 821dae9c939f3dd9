# A gear as a drawing gives it: module, profile shift, stub teeth, tip round, root diameter.
addendum_diameter_mm: 52.8
teeth: 24
module_mm: 2.0
root_diameter_mm: 43.4
pressure_angle_deg: 20
profile_shift: 0.4
addendum_coefficient: 0.8
face_width_mm: 12.5
tip_round_mm: 0.3
targets:
  - {radius_mm: 19.05}
  - name: "smr b"
    radius_mm: 6.35
