"""The robot side's own check of every waypoint before the arm moves. The server's word is not
trusted: a waypoint is refused unless it is finite, has a unit quaternion, lies inside the
workspace, and is within the per-step translation and rotation limits from where the arm is."""

from __future__ import annotations

import dataclasses

import numpy as np

from racer_real.contracts import WAYPOINT_DIM, SceneBounds, Waypoint, rotation_between_deg
from racer_real.errors import ConfigError, SafetyLimitError


@dataclasses.dataclass(frozen=True, kw_only=True)
class SafetyConfig:
    workspace: SceneBounds = SceneBounds()  # the station's own workspace (not the server's)
    # Keyframe steps of the paper's tasks move < 0.45 m and turn < 100 deg; more is a policy gone wrong.
    max_translation_m: float = 0.6
    max_rotation_deg: float = 135.0
    quaternion_tolerance: float = 1e-3  # |norm - 1| above this is refused, not silently normalised

    def __post_init__(self):
        if self.max_translation_m <= 0 or not 0 < self.max_rotation_deg <= 180 or self.quaternion_tolerance <= 0:
            raise ConfigError("max_translation_m must be > 0, max_rotation_deg in (0, 180] and "
                              "quaternion_tolerance > 0")


class WaypointValidator:
    """`check(raw, X_BaseEE)` returns the `Waypoint` to execute or raises `SafetyLimitError`."""

    def __init__(self, config: SafetyConfig = SafetyConfig()):
        self.config = config

    def check(self, raw: np.ndarray | Waypoint, X_BaseEE: np.ndarray) -> Waypoint:
        """`raw`: the 9 numbers as received (or a Waypoint); `X_BaseEE`: the arm's pose now."""
        c = self.config
        a = raw.to_array() if isinstance(raw, Waypoint) else np.asarray(raw, dtype=float).reshape(-1)
        if a.shape != (WAYPOINT_DIM,):
            raise SafetyLimitError(f"waypoint has {a.size} numbers, not {WAYPOINT_DIM}: refused before moving")
        if not np.all(np.isfinite(a)):
            raise SafetyLimitError(f"waypoint has non-finite values {a.tolist()}: refused before moving")
        norm = float(np.linalg.norm(a[3:7]))
        if abs(norm - 1.0) > c.quaternion_tolerance:
            raise SafetyLimitError(f"waypoint quaternion has norm {norm:.4f}, not 1: refused before moving "
                                   "(a policy that emits unnormalised rotations is broken; check its decoder)")
        waypoint = Waypoint.from_array(a)
        if not c.workspace.contains(waypoint.position):
            raise SafetyLimitError(f"waypoint position {np.round(waypoint.position, 3).tolist()} is outside the "
                                   f"workspace {c.workspace.lower} .. {c.workspace.upper}: refused before moving")
        step_m = float(np.linalg.norm(waypoint.position - X_BaseEE[:3, 3]))
        if step_m > c.max_translation_m:
            raise SafetyLimitError(f"waypoint is {step_m:.3f} m from the end effector, the per-step limit is "
                                   f"{c.max_translation_m} m: refused before moving")
        turn_deg = rotation_between_deg(X_BaseEE[:3, :3], waypoint.pose()[:3, :3])
        if turn_deg > c.max_rotation_deg:
            raise SafetyLimitError(f"waypoint turns the gripper {turn_deg:.1f} deg, the per-step limit is "
                                   f"{c.max_rotation_deg} deg: refused before moving")
        return waypoint
