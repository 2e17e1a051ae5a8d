import numpy as np
import pytest
from PIL import Image

from racer_real.calibration.board import BoardConfig, CALIBRATION_DIR, export_board, load_board
from racer_real.errors import ConfigError


@pytest.mark.parametrize("name", ["charuco_default", "chessboard_example", "apriltag_example"])
def test_shipped_boards_load_and_render(name):
    board = load_board(name)
    image = board.render(2000.0)
    w, h = board.size_m
    assert image.shape == (round((h + 2 * board.margin_m) * 2000), round((w + 2 * board.margin_m) * 2000))
    assert image.min() == 0 and image.max() == 255


def test_every_yaml_in_calibration_dir_is_a_valid_board():
    names = [p.stem for p in CALIBRATION_DIR.glob("*.yaml") if "kind:" in p.read_text()]
    assert "charuco_default" in names
    for name in names:
        load_board(name)


@pytest.mark.parametrize("kwargs, message", [
    (dict(marker_length_m=0.04), "smaller than square_length_m"),
    (dict(dictionary="4X4_5O"), "did you mean"),
    (dict(kind="charucco"), "did you mean 'charuco'"),
    (dict(squares_x=12, squares_y=12), "use a larger dictionary"),
    (dict(kind="chessboard", squares_x=6, squares_y=8), "one odd and one even"),
    (dict(kind="apriltag", dictionary="4X4_50"), "APRILTAG"),
])
def test_bad_board_configs_are_clear_errors(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        BoardConfig(**kwargs)


def test_unknown_board_name_suggests(tmp_path):
    with pytest.raises(ConfigError, match="charuco_default"):
        load_board("charuco_defualt")


def test_export_png_is_true_scale(tmp_path, board):
    path = export_board(board, tmp_path / "board.png", dpi=200)
    image = Image.open(path)
    assert image.info["dpi"][0] == pytest.approx(200, abs=0.5)
    art = np.array(image)
    # The pattern's black extent matches the board's size at 200 dpi (within a pixel).
    ppi = 200 / 0.0254
    band = art[int(0.03 * ppi):int(0.2 * ppi)]  # rows through the pattern, above the scale bar and text
    dark_cols = np.where((band < 128).any(axis=0))[0]
    width_px = dark_cols.max() - dark_cols.min() + 1
    assert width_px == pytest.approx(board.size_m[0] * ppi, abs=2)


def test_export_pdf(tmp_path, board):
    path = export_board(board, tmp_path / "board.pdf")
    assert path.read_bytes()[:4] == b"%PDF"
    with pytest.raises(ConfigError, match=".png or .pdf"):
        export_board(board, tmp_path / "board.svg")
