%YAML 1.2
---
pattern: !!str hexagonal_circles
rows: &n 7
cols: *n
spacing_mm: !!float 1.2e1
diameter_mm: 0x6
polarity: dark_on_light
extra: [1, {a: b}, ~]
...
