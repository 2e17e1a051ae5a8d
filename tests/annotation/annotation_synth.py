"""A hand-made augmented pick-and-place episode (no simulator): real poses, small blank images."""

from __future__ import annotations

import numpy as np

from racer_real.contracts import CameraIntrinsics, Observation, Waypoint
from racer_real.dataset import Episode, EpisodeInfo, SceneObject, Step, TransitionType
from racer_real.dataset.schema import waypoint_to_json
from racer_real.language.heuristic import failure_reason
from racer_real.tasks.scene import top_down_grasp

INTRINSICS = CameraIntrinsics.from_fov(32, 24, 87.0, 58.0)
OBJECTS = (SceneObject(name="apple", colour="red", shape="sphere", position=(0.45, 0.0, 0.032)),
           SceneObject(name="lemon", colour="yellow", shape="ellipsoid", position=(0.44, 0.09, 0.026)),
           SceneObject(name="blue bowl", colour="blue", shape="container", position=(0.56, -0.23, 0.0)))


def wp(xyz, gripper_open, ignore_collision=False) -> Waypoint:
    return Waypoint.from_pose(top_down_grasp(np.array(xyz, dtype=float), 0.0), gripper_open, ignore_collision)


def _step(state: Waypoint, action: Waypoint | None, kind=TransitionType.EXPERT, **labels) -> Step:
    obs = Observation(rgb=np.zeros((24, 32, 3), np.uint8), depth_m=np.ones((24, 32), np.float32),
                      intrinsics=INTRINSICS, X_BaseCamera=np.eye(4), joint_positions=np.zeros(7),
                      X_BaseEE=state.pose(), gripper_width_m=0.08 if state.gripper_open else 0.0,
                      gripper_open=state.gripper_open, timestamp_s=0.0)
    return Step.from_observation(obs, action, transition_type=kind, **labels)


def fruit_episode(catastrophic: bool = False) -> Episode:
    """start -> above apple (a mistake 4 cm right of it, recovered) -> grasp -> lift -> over bowl -> release."""
    start, above = wp((0.35, 0.0, 0.45), True), wp((0.45, 0.0, 0.132), True)
    grasp, lift = wp((0.45, 0.0, 0.032), False, True), wp((0.45, 0.0, 0.182), False)
    over, place, up = wp((0.56, -0.23, 0.17), False), wp((0.56, -0.23, 0.07), True, True), wp((0.56, -0.23, 0.17), True)
    mistake = wp((0.45, 0.04, 0.132), True)
    steps = [_step(start, mistake, TransitionType.PERTURBATION, meta={"expert_action": waypoint_to_json(above)})]
    if catastrophic:
        steps.append(_step(mistake, None, TransitionType.CATASTROPHIC, failure_reason="The lemon fell off the table."))
    else:
        steps += [_step(mistake, above, TransitionType.RECOVERY, failure_reason=failure_reason(mistake, above)),
                  _step(above, grasp), _step(grasp, lift), _step(lift, over), _step(over, place), _step(place, up),
                  _step(up, None)]
    info = EpisodeInfo(task="pick_and_place_fruit", goal="put the apple in the blue bowl", seed=3,
                       scene_objects=OBJECTS, parent_id="episode_000000")
    return Episode(info=info, steps=tuple(steps), episode_id="episode_000001")


BUTTONS = (SceneObject(name="red button", colour="red", shape="button", position=(0.45, -0.10, 0.042)),
           SceneObject(name="green button", colour="green", shape="button", position=(0.52, 0.08, 0.042)))


def button_episode() -> Episode:
    """Open at home -> close above the red button -> press -> back off -> over the green one -> press -> back off.

    As the push_buttons expert records it: the first action closes the fingers on the way down."""
    red_up, red_in = wp((0.45, -0.10, 0.111), False), wp((0.45, -0.10, 0.042), False, True)
    green_up, green_in = wp((0.52, 0.08, 0.111), False), wp((0.52, 0.08, 0.042), False, True)
    path = [wp((0.31, 0.0, 0.49), True), red_up, red_in, red_up, green_up, green_in, green_up]
    steps = [_step(a, b) for a, b in zip(path, path[1:])] + [_step(path[-1], None)]
    info = EpisodeInfo(task="push_buttons", goal="push the red button, then the green button", seed=4,
                       scene_objects=BUTTONS, parent_id="episode_000002")
    return Episode(info=info, steps=tuple(steps), episode_id="episode_000003")
