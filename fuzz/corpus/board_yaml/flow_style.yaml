{pattern: asymmetric_circles, rows: 11, cols: 4, spacing_mm: 15, diameter_mm: 9.5, polarity: light_on_dark}
