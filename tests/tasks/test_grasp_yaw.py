"""The experts' grasp yaw is a function of what the camera sees: turning an object into a pose that
looks the same (any turn of a round one, a quarter turn of a square box, a half turn of a lemon)
leaves the grasp label unchanged, and a visible turn turns it."""

import pytest
from scipy.spatial.transform import Rotation

from racer_real.station import DrakeStation, load_scenario


def _first_grasp_yaw_deg(station, body: str, turn_deg: float) -> float:
    X = station.body_pose(body).copy()
    X[:3, :3] = Rotation.from_euler("z", turn_deg, degrees=True).as_matrix() @ X[:3, :3]
    station.set_body_pose(body, X)
    keyframe = station.expert_keyframes()[0]
    return Rotation.from_quat(keyframe.quat_xyzw).as_euler("xyz", degrees=True)[2]


def _variation(station, target):
    return next(v for v in station.task.variations() if v.target[0] == target)


@pytest.mark.parametrize("task, item, body, same_look_turns, visible_turn", [
    ("pick_and_place_fruit", "apple", "apple", (37.0, 121.0), None),
    ("pick_and_place_fruit", "lemon", "lemon", (180.0,), 30.0),
    ("put_item_on_shelf", "soup can", "soup_can", (37.0, 121.0), None),
    ("put_item_on_shelf", "juice box", "juice_box", (90.0, 180.0), 20.0),
])
def test_grasp_yaw_depends_only_on_the_look_of_the_object(task, item, body, same_look_turns, visible_turn):
    station = DrakeStation(load_scenario(), task=task, seed=0)
    station.reset(seed=4, variation=_variation(station, item).index)
    base = _first_grasp_yaw_deg(station, body, 0.0)
    for turn in same_look_turns:
        station.reset(seed=4, variation=_variation(station, item).index)
        assert _first_grasp_yaw_deg(station, body, turn) == pytest.approx(base, abs=0.5), turn
    if visible_turn is not None:
        station.reset(seed=4, variation=_variation(station, item).index)
        turned = _first_grasp_yaw_deg(station, body, visible_turn)
        assert abs(((turned - base + 90) % 180) - 90) == pytest.approx(visible_turn, abs=0.5)
