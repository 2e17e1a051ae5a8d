import numpy as np

from racer_real.contracts import Waypoint
from racer_real.station import DrakeStation, load_scenario
from racer_real.tasks.scene import top_down_grasp


def test_collision_aware_motion_detours_over_the_bowl():
    """Across the bowl just above the table: straight through its walls unless ignore_collision=0."""
    station = DrakeStation(load_scenario(), task="pick_and_place_fruit", seed=0)
    bowl = station.body_pose("blue_bowl")[:3, 3]
    start, goal = bowl + [0, -0.13, 0.03], bowl + [0, 0.13, 0.03]
    station.arm.execute(Waypoint.from_pose(top_down_grasp(start, np.pi / 2), True, False))
    kin = station.kinematics
    safe = station.arm.plan(Waypoint.from_pose(top_down_grasp(goal, np.pi / 2), True, False))
    direct = station.arm.plan(Waypoint.from_pose(top_down_grasp(goal, np.pi / 2), True, True))
    wall_top = bowl[2] + 0.04
    assert max(kin.fk(q)[2, 3] for q in direct) < wall_top  # the straight line goes through the wall
    assert station.arm._path_collides(direct)
    assert max(kin.fk(q)[2, 3] for q in safe) > wall_top + 0.1
    assert not station.arm._path_collides(safe)
    result = station.arm.execute(Waypoint.from_pose(top_down_grasp(goal, np.pi / 2), True, False))
    assert result.status.value == "reached"
    np.testing.assert_allclose(station.body_pose("blue_bowl")[:3, 3], bowl, atol=0.002)  # untouched
