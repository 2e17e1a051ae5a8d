# Plain chessboard: one odd and one even square count so its orientation is unambiguous.
# Must be fully visible in every image.
name: chessboard_example
kind: chessboard
squares_x: 6
squares_y: 7
square_length_m: 0.03
margin_m: 0.01
