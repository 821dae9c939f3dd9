# Default calibration board for the README run: fits the paper camera's field of view
# (~264 × 200 mm at 800 mm) with room for 45° tilts.
pattern: symmetric_circles
rows: 9
cols: 12
spacing_mm: 10.0
diameter_mm: 5.0
polarity: dark_on_light
