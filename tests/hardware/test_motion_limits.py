"""Waypoint refusal rules: each broken limit is named in the error."""

import numpy as np
import pytest

from racer_real.contracts import SceneBounds, Waypoint, pose_matrix
from racer_real.errors import ConfigError, SafetyLimitError
from racer_real.hardware.motion_limits import MotionLimits, check_waypoint

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # EE z pointing down (180 deg about x), (x, y, z, w)
X_NOW = pose_matrix(np.array([0.5, 0.0, 0.4]), DOWN)
LIMITS = MotionLimits(bounds=SceneBounds(lower=(0.2, -0.4, 0.0), upper=(0.8, 0.4, 0.7)),
                      max_step_translation_m=0.2, max_step_rotation_deg=60.0)


def wp(p, q=DOWN):
    return Waypoint(position=np.array(p, float), quat_xyzw=np.array(q, float), gripper_open=True, ignore_collision=True)


def test_allowed_step_passes():
    check_waypoint(wp([0.55, 0.05, 0.35]), X_NOW, LIMITS)


def test_outside_bounds_names_the_axis():
    with pytest.raises(SafetyLimitError, match=r"outside the workspace bounds.*z=-0\.050"):
        check_waypoint(wp([0.5, 0.0, -0.05]), X_NOW, LIMITS)


def test_long_step_names_translation_limit():
    with pytest.raises(SafetyLimitError, match="max_step_translation_m=0.2"):
        check_waypoint(wp([0.5, 0.3, 0.4]), X_NOW, LIMITS)


def test_large_rotation_names_rotation_limit():
    q = np.array([np.cos(np.radians(45)), np.sin(np.radians(45)), 0.0, 0.0])  # 90 deg about z from DOWN
    with pytest.raises(SafetyLimitError, match="max_step_rotation_deg=60.0"):
        check_waypoint(wp([0.5, 0.0, 0.4], q), X_NOW, LIMITS)


def test_limits_are_validated():
    with pytest.raises(ConfigError):
        MotionLimits(max_step_translation_m=0.0)
    with pytest.raises(ConfigError):
        MotionLimits(max_step_rotation_deg=200.0)
