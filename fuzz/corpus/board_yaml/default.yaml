# Default calibration board for the README run: 7 × 9 circles of 10 mm at 20 mm. Big circles
# relative to the distance make the eccentricity, and so Zhang's bias, plainly visible (about
# −0.15 px in fx at this 1/4 scale, −0.85 px at full scale; docs/calibration.md); the board fills
# about ¾ of the paper camera's ~264 × 200 mm field at 800 mm with room for 45° tilts.
pattern: symmetric_circles
rows: 7
cols: 9
spacing_mm: 20.0
diameter_mm: 10.0
polarity: dark_on_light
