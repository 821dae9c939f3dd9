pattern: symmetric_circles
rows: 4
cols: 5
spacing_mm: 10
diameter_mm: 10
