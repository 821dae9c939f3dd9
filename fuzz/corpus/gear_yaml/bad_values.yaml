addendum_diameter_mm: .nan
teeth: 5
targets: {a: 1}
