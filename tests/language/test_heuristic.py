import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from racer_real.contracts import ArmState, Waypoint
from racer_real.errors import ConfigError
from racer_real.language.heuristic import (
    DIRECTIONS,
    INVALID_ACTION_DESCRIPTION,
    LanguageThresholds,
    describe_change,
    failure_analysis,
    failure_reason,
    robot_state_description,
)

DOWN = Rotation.from_quat([1.0, 0.0, 0.0, 0.0])  # gripper pointing down


def wp(xyz=(0.5, 0.0, 0.3), yaw_deg=0.0, open_=True, ignore=False) -> Waypoint:
    q = (DOWN * Rotation.from_euler("z", yaw_deg, degrees=True)).as_quat()
    return Waypoint(position=np.array(xyz, dtype=float), quat_xyzw=q, gripper_open=open_, ignore_collision=ignore)


def test_direction_table_is_the_public_one():
    assert DIRECTIONS == (("backward", 0, 1), ("forward", 0, -1), ("right", 1, 1), ("left", 1, -1),
                          ("up", 2, 1), ("down", 2, -1))


@pytest.mark.parametrize("delta, phrase", [
    ((0.03, 0, 0), "moved backward a little"),
    ((-0.08, 0, 0), "moved forward significantly"),
    ((0, 0.02, 0), "moved right a little"),
    ((0, -0.2, 0), "moved left significantly"),
    ((0, 0, 0.01), "moved up a little"),  # the small threshold itself counts
    ((0, 0, -0.05), "moved down significantly"),  # and so does the large one
    ((0.004, -0.009, 0.0), "didn't move its gripper"),
])
def test_translation_phrases(delta, phrase):
    before = wp()
    after = wp(np.array(before.position) + delta)
    assert robot_state_description(before, after).startswith(f"Then the robot {phrase},")


def test_full_sentence_byte_for_byte():
    before = wp((0.5, 0.0, 0.3), open_=True, ignore=False)
    after = wp((0.53, -0.06, 0.3), yaw_deg=30, open_=False, ignore=True)
    assert robot_state_description(before, after) == (
        "Then the robot moved backward a little and left significantly, rotated the gripper significantly "
        "about its z-axis, and closed the gripper by planning a motion path that allows collisions.")
    assert robot_state_description(before, before) == (
        "Then the robot didn't move its gripper, didn't rotate the gripper, and kept the gripper open.")


@pytest.mark.parametrize("yaw, phrase", [(3, "didn't rotate the gripper"),
                                         (10, "rotated the gripper a little about its z-axis"),
                                         (-45, "rotated the gripper significantly about its z-axis")])
def test_rotation_phrases(yaw, phrase):
    assert phrase in robot_state_description(wp(), wp(yaw_deg=yaw))


def test_gripper_and_collision_phrases():
    closed = robot_state_description(wp(open_=True), wp(open_=False, ignore=False))
    assert closed.endswith("and closed the gripper.")
    opened = robot_state_description(wp(open_=False, ignore=True), wp(open_=True, ignore=False))
    assert opened.endswith("and opened the gripper by planning a motion path that avoids any collision.")
    assert robot_state_description(wp(open_=False), wp(open_=False)).endswith("kept the gripper closed.")


def test_arm_states_and_missing_states():
    before, after = wp(), wp((0.5, 0.0, 0.4))
    state = lambda w: ArmState(joint_positions=np.zeros(7), X_BaseEE=w.pose(), gripper_width_m=0.08,
                               gripper_open=w.gripper_open, timestamp_s=0.0)
    assert robot_state_description(state(before), state(after)) == robot_state_description(before, after)
    assert robot_state_description(None, after) == INVALID_ACTION_DESCRIPTION


def test_imperative_clauses_point_back_to_the_target():
    change = describe_change(wp((0.53, -0.06, 0.3), open_=False), wp((0.5, 0.0, 0.3), open_=True))
    assert change.imperative_clauses() == ["move forward a little and right significantly", "open the gripper"]
    assert change.directions == {"forward", "right"}


def test_failure_reason_against_the_expert():
    expert = wp((0.5, 0.0, 0.1), open_=False)
    executed = wp((0.5, 0.07, 0.12), yaw_deg=12, open_=True)
    assert failure_reason(executed, expert) == (
        "The gripper ended up significantly too far right and a little too far up, is rotated a little about its "
        "z-axis, and is open where it should be closed.")
    analysis = failure_analysis(executed, expert)
    assert analysis.correction.directions == {"left", "down"}
    assert failure_reason(wp((0.505, 0.0, 0.1), yaw_deg=2, open_=False), expert) is None


def test_thresholds_are_configurable_and_checked():
    coarse = LanguageThresholds(small_m=0.05, large_m=0.2)
    assert "didn't move" in robot_state_description(wp(), wp((0.53, 0.0, 0.3)), thresholds=coarse)
    with pytest.raises(ConfigError):
        LanguageThresholds(small_m=0.05, large_m=0.01)
    with pytest.raises(ConfigError):
        LanguageThresholds(small_deg=30.0)
