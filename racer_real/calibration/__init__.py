"""Camera-robot extrinsic calibration: boards, detection, hand-eye solvers, pose planning, files.

The command is `python -m racer_real.calibrate` (see `racer_real.calibration.cli`).
"""

from racer_real.calibration.board import BoardConfig, export_board, load_board
from racer_real.calibration.store import CalibrationRecord, calibration_path, load_calibration

__all__ = ["BoardConfig", "CalibrationRecord", "calibration_path", "export_board", "load_board", "load_calibration"]
