# A gediameter.
addendum_diameter_mm: 44.8
teeth: 24
m!!int odule_mm: 2.0
root_diamete: 0.4
addendum_coeffic?ient: 0.8
face_width_mm: .inf
tipκκκκκκκκκκκκκκκκ_round_mm: 0.3
targets%YAML 1.2modudiametermm: 3.35
