# AprilTag 36h11 grid (4 corners per tag; partial views still work).
name: apriltag_example
kind: apriltag
squares_x: 3
squares_y: 4
marker_length_m: 0.045
marker_separation_m: 0.015
dictionary: APRILTAG_36h11
margin_m: 0.012
