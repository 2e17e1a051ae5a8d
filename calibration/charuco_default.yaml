# Default ChArUco target: fits A4 and US Letter at true scale (180 x 252 mm + 10 mm margin).
# Export: python -m racer_real.calibrate --export-board board.pdf ; print at 100 %.
name: charuco_default
kind: charuco
squares_x: 5
squares_y: 7
square_length_m: 0.036
marker_length_m: 0.027
dictionary: 4X4_50
margin_m: 0.01
