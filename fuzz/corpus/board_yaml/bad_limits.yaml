pattern: symmetric_circles
rows: 1
cols: 2147483647
spacing_mm: .inf
diameter_mm: .nan
