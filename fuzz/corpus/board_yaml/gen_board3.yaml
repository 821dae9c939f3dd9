pattern: symmetric_circles
rows: 4
cols: 5
spacing_mm: 20.0
diameter_mm: 10.0
polarity: light_on_dark
