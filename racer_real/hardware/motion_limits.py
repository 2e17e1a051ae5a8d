"""Checks a waypoint against the workspace and the per-step limits before an arm moves.

Kept apart from the franky adapter so the same refusal rules (and messages) apply to any arm
and can be tested without one.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from racer_real.contracts import SceneBounds, Waypoint, quat_xyzw_to_matrix, rotation_between_deg
from racer_real.errors import ConfigError, SafetyLimitError


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotionLimits:
    """What one waypoint may ask of the arm."""

    bounds: SceneBounds = SceneBounds()  # the EE position must stay inside this box (base frame)
    max_step_translation_m: float = 0.35  # largest EE translation of one waypoint
    max_step_rotation_deg: float = 120.0  # largest EE rotation of one waypoint

    def __post_init__(self):
        if self.max_step_translation_m <= 0 or self.max_step_rotation_deg <= 0:
            raise ConfigError(f"per-step limits must be positive, got max_step_translation_m="
                              f"{self.max_step_translation_m}, max_step_rotation_deg={self.max_step_rotation_deg}")
        if self.max_step_rotation_deg > 180:
            raise ConfigError(f"max_step_rotation_deg is at most 180, got {self.max_step_rotation_deg}")


def check_waypoint(waypoint: Waypoint, X_BaseEE_now: np.ndarray, limits: MotionLimits) -> None:
    """Raise `SafetyLimitError` naming the broken limit; return quietly when the step is allowed."""
    p = waypoint.position
    if not limits.bounds.contains(p):
        lower, upper = np.array(limits.bounds.lower), np.array(limits.bounds.upper)
        axes = [f"{'xyz'[i]}={p[i]:+.3f} not in [{lower[i]:+.3f}, {upper[i]:+.3f}]"
                for i in range(3) if not lower[i] <= p[i] <= upper[i]]
        raise SafetyLimitError(
            f"waypoint position {np.round(p, 3).tolist()} m is outside the workspace bounds "
            f"({'; '.join(axes)}): refused before moving. Widen MotionLimits.bounds if the target is safe.")
    step_m = float(np.linalg.norm(p - X_BaseEE_now[:3, 3]))
    if step_m > limits.max_step_translation_m:
        raise SafetyLimitError(
            f"waypoint is {step_m:.3f} m from the current end-effector position, more than "
            f"max_step_translation_m={limits.max_step_translation_m} m: refused before moving. "
            "Send intermediate waypoints or raise the limit.")
    step_deg = rotation_between_deg(X_BaseEE_now[:3, :3], quat_xyzw_to_matrix(waypoint.quat_xyzw))
    if step_deg > limits.max_step_rotation_deg:
        raise SafetyLimitError(
            f"waypoint rotates the end effector by {step_deg:.1f} deg, more than "
            f"max_step_rotation_deg={limits.max_step_rotation_deg} deg: refused before moving. "
            "Send intermediate waypoints or raise the limit.")
