"""The PerAct keyframe heuristic on synthetic dense streams, and RACER's crucial keyframes."""

import numpy as np

from racer_real.contracts import SceneBounds, Waypoint
from racer_real.dataset.keyframes import CrucialKind, discover_keyframes, find_crucial_keyframes

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # gripper pointing down (180 deg about x)


def _stream(n, still, closed_from=None):
    velocities = np.full((n, 7), 0.5)
    velocities[list(still)] = 0.0
    velocities[list(still), 3] = 0.09  # below the 0.1 rad/s threshold still counts as stopped
    gripper = [closed_from is None or i < closed_from for i in range(n)]
    return gripper, velocities


def test_stop_gripper_change_and_last_frame():
    gripper, velocities = _stream(50, [10, 11, 12, 24, 25, 26, 47, 48, 49], closed_from=25)
    # 10: stopped (11, 12 in the cooldown); 25: gripper closes (24-26 are not steady, so no stop);
    # 47: stopped; 48: never a stop (second to last); 49: last frame
    assert discover_keyframes(gripper, velocities) == [10, 25, 47, 49]


def test_cooldown_is_four_frames():
    gripper, velocities = _stream(40, range(10, 21))
    assert discover_keyframes(gripper, velocities) == [10, 15, 20, 39]


def test_keyframe_next_to_last_is_dropped():
    gripper, velocities = _stream(30, [], closed_from=28)
    assert discover_keyframes(gripper, velocities) == [29]  # 28 (gripper change) sits right before the last


def _wp(x, y, z, open_, quat=DOWN):
    return Waypoint(position=np.array([x, y, z]), quat_xyzw=quat, gripper_open=open_, ignore_collision=False)


PICK_AND_PLACE = [
    _wp(0.30, 0.0, 0.50, True),  # 0 start
    _wp(0.50, 0.1, 0.25, True),  # 1 above the apple
    _wp(0.50, 0.1, 0.05, False),  # 2 grasp
    _wp(0.50, 0.1, 0.25, False),  # 3 lift
    _wp(0.50, -0.2, 0.25, False),  # 4 above the bowl
    _wp(0.50, -0.2, 0.08, True),  # 5 release
    _wp(0.50, -0.2, 0.25, True),  # 6 retreat
]


def test_crucial_keyframes_of_pick_and_place():
    found = [(c.index, c.kind, c.target_index, c.reference_index) for c in find_crucial_keyframes(PICK_AND_PLACE)]
    assert found == [(1, CrucialKind.ALIGNMENT, 2, None), (2, CrucialKind.GRASP, None, 1),
                     (4, CrucialKind.ALIGNMENT, 5, None), (5, CrucialKind.PLACE, None, 4)]


def test_alignment_walks_back_along_the_approach_line():
    frames = [_wp(0.3, 0.0, 0.5, True), _wp(0.5, 0.1, 0.35, True), _wp(0.5, 0.11, 0.2, True),
              _wp(0.5, 0.1, 0.05, False), _wp(0.5, 0.1, 0.3, False)]
    grasp = find_crucial_keyframes(frames)[1]
    assert grasp.kind is CrucialKind.GRASP and grasp.alignment_indices == (1, 2) and grasp.reference_index == 1
    assert find_crucial_keyframes(frames)[2].kind is CrucialKind.PLACE  # the last keyframe places


def test_pure_rotation_and_drawer_pull():
    turn = np.array([0.9238795, 0.3826834, 0.0, 0.0])  # 45 deg more about x
    frames = [_wp(0.3, 0.0, 0.5, True), _wp(0.6, 0.0, 0.2, False),  # grasp a handle straight away: no alignment
              _wp(0.45, 0.0, 0.2, False), _wp(0.45, 0.0, 0.2, False, quat=turn), _wp(0.4, 0.0, 0.3, True)]
    found = find_crucial_keyframes(frames)
    # the grasp has no alignment point so it is not perturbed; the pull (followed by a pure rotation)
    # is a place that interpolates back toward the grasp
    assert [(c.index, c.kind, c.reference_index, c.reason) for c in found] == [
        (2, CrucialKind.PLACE, 1, "next keyframe is a pure rotation")]


def test_keyframes_outside_bounds_are_skipped():
    bounds = SceneBounds(lower=(0.0, -0.5, 0.1), upper=(1.0, 0.5, 1.0))  # the grasp at z = 0.05 is outside
    # no grasp, so the state machine never looks for a place either
    assert find_crucial_keyframes(PICK_AND_PLACE, bounds=bounds) == []
