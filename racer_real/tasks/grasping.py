"""Keyframe patterns shared by the scripted experts (RLBench style: approach, act, retreat)."""

from __future__ import annotations

import numpy as np

from racer_real.contracts import Waypoint
from racer_real.tasks.scene import top_down_grasp

APPROACH_M = 0.10  # pre-grasp / pre-place height above the target
HOME_YAW_RAD = 0.0  # yaw of the TCP's x axis at the Panda's home pose (measured by FK)


HALF_TURN, QUARTER_TURN, ROUND = np.pi, np.pi / 2, 0.0  # how often an object's look repeats as it turns


def closest_yaw(yaw: float, period: float = HALF_TURN) -> float:
    """The equivalent grasp yaw nearest the home yaw, so joint 7 stays well inside its limits.

    A parallel gripper is symmetric under a half turn; a grasp across a square face also under a
    quarter turn (`period=QUARTER_TURN`); a round object looks the same at every yaw (`ROUND`: the
    home yaw). One yaw per look of the object keeps the label learnable: poses that the camera
    cannot tell apart get the same grasp.
    """
    if period == ROUND:
        return HOME_YAW_RAD
    candidates = yaw + period * np.arange(-8, 9)
    return float(candidates[np.argmin(np.abs(candidates - HOME_YAW_RAD))])


def lift(X: np.ndarray, height_m: float) -> np.ndarray:
    X = X.copy()
    X[2, 3] += height_m
    return X


def grasp_keyframes(position: np.ndarray, yaw: float) -> list[Waypoint]:
    """Above the object (open), down to it and close, then lift it."""
    X_grasp = top_down_grasp(np.asarray(position, dtype=float), yaw)
    return [
        Waypoint.from_pose(lift(X_grasp, APPROACH_M), gripper_open=True, ignore_collision=False),
        Waypoint.from_pose(X_grasp, gripper_open=False, ignore_collision=True),
        Waypoint.from_pose(lift(X_grasp, APPROACH_M + 0.05), gripper_open=False, ignore_collision=False),
    ]


def place_keyframes(position: np.ndarray, yaw: float) -> list[Waypoint]:
    """Over the target (closed), down and open, then retreat up."""
    X_place = top_down_grasp(np.asarray(position, dtype=float), yaw)
    return [
        Waypoint.from_pose(lift(X_place, APPROACH_M), gripper_open=False, ignore_collision=False),
        Waypoint.from_pose(X_place, gripper_open=True, ignore_collision=True),
        Waypoint.from_pose(lift(X_place, APPROACH_M), gripper_open=True, ignore_collision=True),
    ]
