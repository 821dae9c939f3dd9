pattern: hexagonal_circles
rows: 5
cols: 3
spacing_mm: 20.0
diameter_mm: 10.0
polarity: dark_on_light
