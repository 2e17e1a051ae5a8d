"""The board as the twin sees it: a textured thin plate welded to the Panda flange (panda_link8).

Mount (`X_FlangeBoard`, documented in docs/calibration.md): the printed face looks along the
flange's +Z (out of the hand), its centre on the flange axis `standoff_m` from the flange, board
+X along flange +X and board +Y along flange -Y (a 180 deg turn about X, because the board's own
+Z points into the print). The plate is visual geometry only, so it never changes the physics.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tempfile
from pathlib import Path

import cv2
import numpy as np

from racer_real.calibration.board import BoardConfig
from racer_real.config import atomic_write_bytes, atomic_write_text, to_plain

BOARD_RENDER_LABEL = 4242  # label-image id of the board (any id the station's tasks do not use)
TEXTURE_PIXELS_PER_M = 4000.0  # 0.25 mm texels: finer than the D455 sees at any usable distance


@dataclasses.dataclass(frozen=True, kw_only=True)
class BoardMount:
    standoff_m: float = 0.13  # flange to the printed face, clear of the Franka Hand's fingertips
    thickness_m: float = 0.004  # plate behind the print
    plate_rgba: tuple[float, float, float, float] = (0.35, 0.35, 0.38, 1.0)

    def __post_init__(self):
        if self.standoff_m <= 0 or self.thickness_m <= 0:
            raise ValueError("BoardMount.standoff_m and thickness_m must be positive")


def X_FlangeBoard(board: BoardConfig, mount: BoardMount = BoardMount()) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X[:3, 3] = np.array([0.0, 0.0, mount.standoff_m]) - X[:3, :3] @ board.center_m
    return X


def write_board_mesh(board: BoardConfig, folder: Path | None = None) -> Path:
    """OBJ (+ MTL + PNG texture) of the printed face in the board frame; cached by content."""
    key = hashlib.sha1(json.dumps(to_plain(board), sort_keys=True).encode()).hexdigest()[:12]
    folder = Path(folder or Path(tempfile.gettempdir()) / "racer_real_boards") / f"{board.name}_{key}"
    obj_path = folder / "board.obj"
    if obj_path.is_file():
        return obj_path
    texture = board.render(TEXTURE_PIXELS_PER_M, with_margin=True)
    ok, png = cv2.imencode(".png", texture)
    assert ok
    atomic_write_bytes(folder / "board.png", png.tobytes(), fsync=False)
    atomic_write_text(folder / "board.mtl", "newmtl board\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd board.png\n",
                      fsync=False)
    w, h = board.size_m
    m = board.margin_m
    # The face is the plane z = 0; the texture's top row is board y = -m (OBJ's v runs bottom-up).
    corners = [(-m, -m), (w + m, -m), (w + m, h + m), (-m, h + m)]
    lines = ["mtllib board.mtl", "usemtl board"]
    lines += [f"v {x:.6f} {y:.6f} 0" for x, y in corners]
    lines += [f"vt {(x + m) / (w + 2 * m):.6f} {1 - (y + m) / (h + 2 * m):.6f}" for x, y in corners]
    lines += ["vn 0 0 -1", "f 1/1/1 4/4/1 3/3/1", "f 1/1/1 3/3/1 2/2/1"]  # wound so the normal is -Z (the camera side)
    atomic_write_text(obj_path, "\n".join(lines) + "\n", fsync=False)
    return obj_path


class BoardAttachment:
    """`add(plant, parser, flange_frame)` before Finalize(): the station's attachment protocol."""

    def __init__(self, board: BoardConfig, mount: BoardMount = BoardMount(), cache_dir: Path | None = None):
        self.board = board
        self.mount = mount
        self.cache_dir = cache_dir

    @property
    def X_FlangeBoard(self) -> np.ndarray:
        return X_FlangeBoard(self.board, self.mount)

    def add(self, plant, parser, flange_frame) -> None:
        from pydrake.geometry import Box, GeometryInstance, IllustrationProperties, Mesh, PerceptionProperties
        from pydrake.geometry import RenderLabel, Rgba
        from pydrake.math import RigidTransform

        body = flange_frame.body()
        X_BodyBoard = flange_frame.GetFixedPoseInBodyFrame() @ RigidTransform(self.X_FlangeBoard)
        obj = write_board_mesh(self.board, self.cache_dir)
        face = GeometryInstance(X_BodyBoard, Mesh(str(obj)), "calibration_board_face")
        face.set_illustration_properties(IllustrationProperties())
        face_perception = PerceptionProperties()
        face_perception.AddProperty("label", "id", RenderLabel(BOARD_RENDER_LABEL))
        face.set_perception_properties(face_perception)
        plant.RegisterVisualGeometry(body, face)
        w, h = self.board.size_m
        m, t = self.board.margin_m, self.mount.thickness_m
        # The plate sits just behind the print (+Z of the board frame) so it never covers the face.
        X_BoardPlate = RigidTransform(p=[w / 2, h / 2, 0.0005 + t / 2])
        plate = GeometryInstance(X_BodyBoard @ X_BoardPlate, Box(w + 2 * m, h + 2 * m, t), "calibration_board_plate")
        rgba = Rgba(*self.mount.plate_rgba)
        illustration, perception = IllustrationProperties(), PerceptionProperties()
        illustration.AddProperty("phong", "diffuse", rgba)
        perception.AddProperty("phong", "diffuse", rgba)
        perception.AddProperty("label", "id", RenderLabel(BOARD_RENDER_LABEL))
        plate.set_illustration_properties(illustration)
        plate.set_perception_properties(perception)
        plant.RegisterVisualGeometry(body, plate)
