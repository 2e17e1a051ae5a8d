"""Calibration targets: ChArUco (default), plain chessboard, AprilTag 36h11 grid.

A target is a `BoardConfig` loaded from YAML under `calibration/`. Its frame follows OpenCV:
origin at the board's top-left outer corner, +X along the columns, +Y down the rows, +Z into
the board (away from a camera that sees the printed face). Every length is in metres.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from racer_real.config import atomic_write_bytes, load_yaml_file
from racer_real.errors import ConfigError, closest_names

KINDS = ("charuco", "chessboard", "apriltag")
CALIBRATION_DIR = Path(__file__).resolve().parents[2] / "calibration"
_DICTIONARIES = {name[len("DICT_"):]: getattr(cv2.aruco, name) for name in dir(cv2.aruco)
                 if name.startswith("DICT_") and name.upper() == name}


@dataclasses.dataclass(frozen=True, kw_only=True)
class BoardConfig:
    """A printed calibration target."""

    name: str = "charuco_default"
    kind: str = "charuco"  # one of KINDS
    squares_x: int = 5  # squares along +X (chessboard/charuco); markers along +X (apriltag)
    squares_y: int = 7  # squares (or markers) along +Y
    square_length_m: float = 0.036  # side of one chessboard square (charuco, chessboard)
    marker_length_m: float = 0.027  # side of one marker's black border (charuco, apriltag)
    marker_separation_m: float = 0.0  # gap between markers (apriltag grid)
    dictionary: str = "4X4_50"  # cv2.aruco predefined dictionary without the DICT_ prefix
    first_marker_id: int = 0  # the board's first marker id (lets several boards share a dictionary)
    margin_m: float = 0.01  # white border printed (and modelled in the twin) around the pattern

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ConfigError(f"board {self.name!r}: unknown kind {self.kind!r}; {closest_names(self.kind, KINDS)}")
        if self.squares_x < 2 or self.squares_y < 2:
            raise ConfigError(f"board {self.name!r}: needs at least 2x2 squares, got {self.squares_x}x{self.squares_y}")
        if self.kind in ("charuco", "apriltag") and self.dictionary.upper() not in _DICTIONARIES:
            raise ConfigError(f"board {self.name!r}: unknown dictionary {self.dictionary!r}; "
                              f"{closest_names(self.dictionary.upper(), list(_DICTIONARIES))}")
        if self.kind == "apriltag" and "APRILTAG" not in self.dictionary.upper():
            raise ConfigError(f"board {self.name!r}: kind apriltag needs an APRILTAG_* dictionary, got {self.dictionary!r}")
        if self.kind == "charuco":
            if not 0 < self.marker_length_m < self.square_length_m:
                raise ConfigError(f"board {self.name!r}: marker_length_m ({self.marker_length_m}) must be positive "
                                  f"and smaller than square_length_m ({self.square_length_m})")
        elif self.kind == "chessboard":
            if self.square_length_m <= 0:
                raise ConfigError(f"board {self.name!r}: square_length_m must be positive")
            if (self.squares_x + self.squares_y) % 2 == 0:
                # With one odd and one even count the pattern has no 180-degree symmetry.
                raise ConfigError(f"board {self.name!r}: a chessboard needs one odd and one even square count "
                                  f"(got {self.squares_x}x{self.squares_y}), or its orientation is ambiguous")
        else:
            if self.marker_length_m <= 0 or self.marker_separation_m < 0:
                raise ConfigError(f"board {self.name!r}: apriltag needs marker_length_m > 0 and marker_separation_m >= 0")
        if self.kind != "chessboard":
            n_markers = self.num_markers
            dict_size = cv2.aruco.getPredefinedDictionary(self.cv_dictionary_id).bytesList.shape[0]
            if self.first_marker_id < 0 or self.first_marker_id + n_markers > dict_size:
                raise ConfigError(f"board {self.name!r}: needs marker ids {self.first_marker_id}.."
                                  f"{self.first_marker_id + n_markers - 1} but {self.dictionary} has {dict_size}; "
                                  "use a larger dictionary or fewer squares")
        if self.margin_m < 0:
            raise ConfigError(f"board {self.name!r}: margin_m must be >= 0")

    @property
    def cv_dictionary_id(self) -> int:
        return _DICTIONARIES[self.dictionary.upper()]

    @property
    def num_markers(self) -> int:
        if self.kind == "charuco":
            return (self.squares_x * self.squares_y) // 2
        if self.kind == "apriltag":
            return self.squares_x * self.squares_y
        return 0

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the pattern, without the margin."""
        if self.kind == "apriltag":
            pitch = self.marker_length_m + self.marker_separation_m
            return (self.squares_x * pitch - self.marker_separation_m, self.squares_y * pitch - self.marker_separation_m)
        return (self.squares_x * self.square_length_m, self.squares_y * self.square_length_m)

    @property
    def center_m(self) -> np.ndarray:
        """The pattern's centre in the board frame."""
        w, h = self.size_m
        return np.array([w / 2, h / 2, 0.0])

    def describe(self) -> str:
        w, h = self.size_m
        if self.kind == "charuco":
            detail = (f"{self.squares_x}x{self.squares_y} squares of {self.square_length_m * 1e3:g} mm, "
                      f"markers {self.marker_length_m * 1e3:g} mm, {self.dictionary}")
        elif self.kind == "chessboard":
            detail = f"{self.squares_x}x{self.squares_y} squares of {self.square_length_m * 1e3:g} mm"
        else:
            detail = (f"{self.squares_x}x{self.squares_y} tags of {self.marker_length_m * 1e3:g} mm, "
                      f"gap {self.marker_separation_m * 1e3:g} mm, {self.dictionary}")
        return f"{self.name}: {self.kind} {detail} ({w * 1e3:g} x {h * 1e3:g} mm)"

    def cv_board(self):
        """The OpenCV board object (None for a plain chessboard)."""
        dictionary = cv2.aruco.getPredefinedDictionary(self.cv_dictionary_id) if self.kind != "chessboard" else None
        ids = np.arange(self.first_marker_id, self.first_marker_id + self.num_markers, dtype=np.int32)
        if self.kind == "charuco":
            return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_length_m,
                                          self.marker_length_m, dictionary, ids)
        if self.kind == "apriltag":
            return cv2.aruco.GridBoard((self.squares_x, self.squares_y), self.marker_length_m,
                                       self.marker_separation_m, dictionary, ids)
        return None

    def chessboard_corners(self) -> np.ndarray:
        """(N, 3) inner corners of a plain chessboard, row by row (OpenCV's detection order)."""
        xs = np.arange(1, self.squares_x) * self.square_length_m
        ys = np.arange(1, self.squares_y) * self.square_length_m
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)

    def render(self, pixels_per_m: float, with_margin: bool = True) -> np.ndarray:
        """The printed face as a grayscale uint8 image at `pixels_per_m` (row 0 = board y = 0)."""
        w, h = self.size_m
        size = (int(round(w * pixels_per_m)), int(round(h * pixels_per_m)))
        if self.kind == "chessboard":
            sq = self.square_length_m * pixels_per_m
            v, u = np.mgrid[0:size[1], 0:size[0]]
            image = np.where(((u // sq).astype(int) + (v // sq).astype(int)) % 2 == 0, 0, 255).astype(np.uint8)
        else:
            image = self.cv_board().generateImage(size, marginSize=0, borderBits=1)
        if with_margin and self.margin_m > 0:
            m = int(round(self.margin_m * pixels_per_m))
            image = cv2.copyMakeBorder(image, m, m, m, m, cv2.BORDER_CONSTANT, value=255)
        return image


def board_path(name_or_path: str | Path) -> Path:
    """A board YAML: a path, or a name of a file in `calibration/` (without .yaml)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        return path
    candidate = CALIBRATION_DIR / f"{name_or_path}.yaml"
    if not candidate.is_file():
        names = sorted(p.stem for p in CALIBRATION_DIR.glob("*.yaml") if _is_board_file(p))
        raise ConfigError(f"no board named {name_or_path!r} in {CALIBRATION_DIR}; {closest_names(str(name_or_path), names)}")
    return candidate


def _is_board_file(path: Path) -> bool:
    try:
        return "kind" in path.read_text()
    except OSError:
        return False


def load_board(name_or_path: str | Path = "charuco_default") -> BoardConfig:
    return load_yaml_file(BoardConfig, board_path(name_or_path))


A4_MM = (210.0, 297.0)


def export_board(board: BoardConfig, path: str | Path, dpi: int = 300) -> Path:
    """Write a printable page (PNG or PDF) with the board at true scale and a 100 mm check bar."""
    from PIL import Image, ImageDraw

    path = Path(path)
    if path.suffix.lower() not in (".png", ".pdf"):
        raise ConfigError(f"--export-board writes .png or .pdf, got {path.name!r}")
    ppm = dpi / 0.0254
    art = board.render(ppm, with_margin=True)
    page_w_mm = max(A4_MM[0], art.shape[1] / ppm * 1e3 + 20)
    page_h_mm = max(A4_MM[1], art.shape[0] / ppm * 1e3 + 45)
    page = Image.new("L", (int(page_w_mm / 1e3 * ppm), int(page_h_mm / 1e3 * ppm)), 255)
    x0 = (page.width - art.shape[1]) // 2
    y0 = int(0.010 * ppm)
    page.paste(Image.fromarray(art), (x0, y0))
    draw = ImageDraw.Draw(page)
    bar_y = y0 + art.shape[0] + int(0.008 * ppm)
    bar_len = int(round(0.100 * ppm))
    draw.rectangle([x0, bar_y, x0 + bar_len, bar_y + max(2, int(0.001 * ppm))], fill=0)
    draw.text((x0, bar_y + int(0.003 * ppm)),
              f"{board.describe()}\nPrint at 100% (no 'fit to page'). The bar above must measure 100 mm; "
              "if not, fix the YAML lengths.", fill=0, font_size=int(0.003 * ppm))
    import io

    buffer = io.BytesIO()
    if path.suffix.lower() == ".pdf":
        page.save(buffer, format="PDF", resolution=float(dpi))
    else:
        page.save(buffer, format="PNG", dpi=(dpi, dpi))
    atomic_write_bytes(path, buffer.getvalue())
    return path
