"""The evaluation's scripted instructor, driven in the twin by an arm that does what it is told."""

import dataclasses
import json

import numpy as np

from racer_real.contracts import Waypoint
from racer_real.evaluation.instructor import ExpertInstructor
from racer_real.language.semantics import read_instruction
from racer_real.runtime.environment import SimEnvironment
from racer_real.station import DrakeStation, load_scenario

TASK, SEED = "pick_and_place_fruit", 0  # banana -> green tray, 5 expert motions


def _started(mode: str, episode_id: str, task: str = TASK):
    """The twin at the test episode of `task` and an instructor of `mode` started on it."""
    station = DrakeStation(load_scenario(None), task=task, seed=0)
    station.reset(seed=SEED)
    env = SimEnvironment(station, episode_id=episode_id)
    instructor = ExpertInstructor(mode)
    instructor.start(env)
    return station, env, instructor


def _told_and_done(station, env, oracle) -> Waypoint:
    """One step: the oracle's instruction, then the arm moves to the keyframe it told."""
    obs = env.observe()
    oracle.before_step(obs, env.goal)
    told = oracle.asked
    station.arm.execute(told)
    oracle.executed(obs, told)
    return told


def test_oracle_instructions_lead_an_obedient_arm_to_success_and_explain_a_miss():
    station, env, oracle = _started("oracle", "instructor-test")
    names = [o.name for o in station.task.scene_objects(station)]
    texts, missed = [], False
    for _ in range(12):
        obs = env.observe()
        text = oracle.before_step(obs, env.goal)
        assert text, "the expert still has keyframes before success"
        texts.append(text)
        target = oracle._asked
        if not missed and not target.gripper_open:  # miss the grasp once: 4 cm short, fingers stay open
            missed = True
            target = Waypoint(position=target.position + np.array([0.0, 0.0, 0.04]), quat_xyzw=target.quat_xyzw,
                              gripper_open=True, ignore_collision=target.ignore_collision)
        station.arm.execute(target)
        oracle.executed(obs, target)
        if station.task_success():
            break
    assert station.task_success(), texts
    assert len(texts) == 6  # 5 expert motions plus the repeated grasp
    assert all(len(t.split()) >= 8 for t in texts)  # rich, not a bare direction
    assert any("banana" in t for t in texts) and any("tray" in t for t in texts)
    # The step after the miss carries a failure analysis and asks for the grasp again.
    miss = next(i for i, t in enumerate(texts) if read_instruction(t, names).gripper == "close")
    assert read_instruction(texts[miss + 1], names).gripper == "close"
    assert len(texts[miss + 1]) > len(texts[miss])  # the same move, now with what went wrong first
    # Every motion but the last is judged by the next instruction: one first try missed, its retry reached.
    counts = oracle.reach_counts()
    assert counts == {"first_tries": 4, "first_reached": 3, "retries": 1, "retry_reached": 1, "replans": 0}, counts
    assert json.loads(json.dumps(counts)) == counts  # plain ints: episodes.jsonl once held "0" strings
    oracle.start(env)
    assert oracle.reach_counts() == {"first_tries": 0, "first_reached": 0, "retries": 0, "retry_reached": 0,
                                     "replans": 0}
    oracle.close()


def test_scripted_human_corrects_only_a_wrong_supervisor_instruction():
    station, env, human = _started("human", "human-test")
    oracle = ExpertInstructor("oracle")
    oracle.start(env)
    obs = env.observe()
    assert human.before_step(obs, env.goal) is None  # RACER+H: the supervisor speaks first
    right = oracle.before_step(obs, env.goal)
    assert human.review(obs, env.goal, right) is None
    correction = human.review(obs, env.goal, "Move up significantly and open the gripper to leave the lemon.")
    assert correction and len(correction.split()) <= 6  # a simple instruction, as the paper's humans gave
    human.close()
    oracle.close()


def test_a_step_asked_again_without_a_motion_is_not_called_a_miss():
    # The server held the step (or the validator refused it): nothing moved, so nothing went wrong.
    _, env, oracle = _started("oracle", "instructor-hold")
    obs = env.observe()
    first = oracle.before_step(obs, env.goal)
    assert oracle.before_step(obs, env.goal) == first
    oracle.close()


def test_a_grasp_turned_half_a_turn_about_its_approach_axis_counts_as_reached():
    station, env, oracle = _started("oracle", "instructor-symmetry")
    oracle.before_step(env.observe(), env.goal)
    target = oracle._asked
    station.arm.execute(target)
    obs = env.observe()
    assert oracle.expert.reached(obs, target)

    def turned(degrees: float):
        c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
        about_approach = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
        return dataclasses.replace(obs, X_BaseEE=obs.X_BaseEE @ about_approach)

    assert oracle.expert.reached(turned(180.0), target)  # the parallel gripper's symmetry
    assert not oracle.expert.reached(turned(90.0), target) and not oracle.expert.reached(turned(30.0), target)
    oracle.close()


def test_the_release_names_the_carried_item_not_the_shelf_it_goes_on():
    # The oracle re-labels the whole history every step. It once did so with the objects where they
    # are now: the grasp, recomputed with the item already up at the shelf, found the shelf nearer
    # and "held" it, so the release said "let the bottom shelf rest in the soup can". It labels with
    # the objects where they were when the episode began, as the recorder's episodes store them.
    station, env, oracle = _started("oracle", "instructor-shelf", task="put_item_on_shelf")
    item, shelf = (o.name for o in oracle._objects() if o.name in env.goal)  # goal: put ITEM on the SHELF
    names = [o.name for o in station.task.scene_objects(station)]
    releases = []
    for _ in range(8):
        obs = env.observe()
        text = oracle.before_step(obs, env.goal)
        if text is None:
            break
        if read_instruction(text, names).gripper == "open":
            releases.append(text)
        station.arm.execute(oracle._asked)
        oracle.executed(obs, oracle._asked)
    assert station.task_success() and releases
    for text in releases:
        assert text.index(item) < text.index(shelf), text
    oracle.close()


def test_a_press_left_undone_is_asked_again_not_skipped():
    # Above a button before and after its press the arm stands at the same pose: an arm that stays up
    # there instead of pressing has "reached" the back-off keyframe, and the oracle once went past the
    # unpressed button (and, with nothing left to say, the actor got the bare goal for the rest).
    station, env, oracle = _started("oracle", "instructor-press", task="push_buttons")
    names = [o.name for o in oracle._objects()]
    above = _told_and_done(station, env, oracle)
    obs = env.observe()
    oracle.before_step(obs, env.goal)
    press = oracle._asked
    assert press.position[2] < above.position[2] - 0.05
    oracle.executed(obs, above)  # told to press, it stayed where it was
    text = oracle.before_step(env.observe(), env.goal)
    assert np.array_equal(oracle._asked.position, press.position), text
    assert "down" in read_instruction(text, names).directions and "press" in text.lower()
    oracle.close()


def test_a_press_that_did_not_click_is_asked_for_again():
    # 4.5 mm short of its depth a press is within the 2 cm reach check, yet the cap moved too
    # little to register: the instructor, beside the robot's twin, asks for the arm back above the
    # button and for the press again.
    station, env, oracle = _started("oracle", "instructor-press", task="push_buttons")
    names = [o.name for o in station.task.scene_objects(station)]
    texts, shallow = [], False
    for _ in range(12):
        obs = env.observe()
        text = oracle.before_step(obs, env.goal)
        if text is None:
            break
        texts.append(text)
        target = oracle._asked
        if not shallow and target.ignore_collision and target.position[2] < obs.X_BaseEE[2, 3] - 0.03:
            shallow = True
            target = dataclasses.replace(target, position=target.position + np.array([0.0, 0.0, 0.0045]))
        station.arm.execute(target)
        oracle.executed(obs, target)
        if station.task_success():
            break
    assert shallow and station.task_success(), texts
    presses = len(station.variation.target)
    # above, press, up per button but the last up; and up and the press again
    assert len(texts) == 3 * presses + 1
    press, again = (read_instruction(texts[k], names) for k in (1, 2))
    assert "down" in press.directions and "up" in again.directions and press.objects & again.objects
    assert read_instruction(texts[3], names).directions == press.directions
    counts = oracle.reach_counts()
    assert counts["first_tries"] - counts["first_reached"] == 1 and counts["retry_reached"] == 1, counts
    oracle.close()


def test_an_item_knocked_away_is_planned_for_where_it_lies():
    # A lemon that slipped out of a grasp rolled 16 cm away, and the oracle kept asking the closed
    # hand back down to where it had been for the 16 steps left. The instructor watches the robot's
    # twin and plans again from the item's new place.
    station, env, oracle = _started("oracle", "instructor-knocked")
    fruit = station.variation.target[0]
    names = [o.name for o in station.task.scene_objects(station)]
    _told_and_done(station, env, oracle)  # above the fruit
    X = station.body_pose(fruit)
    X[1, 3] += 0.07  # knocked 7 cm to the side
    station.set_body_pose(fruit, X)
    station.advance(0.3)
    moved_to = station.body_pose(fruit)[:2, 3]
    texts = []
    for _ in range(8):
        obs = env.observe()
        text = oracle.before_step(obs, env.goal)
        if text is None:
            break
        texts.append(text)
        if len(texts) == 1:  # go above the item where it lies, a first try: nothing to explain
            assert oracle.asked.gripper_open and np.linalg.norm(oracle.asked.position[:2] - moved_to) < 0.01, text
            assert "ended up" not in text and read_instruction(text, names).gripper != "close", text
        station.arm.execute(oracle.asked)
        oracle.executed(obs, oracle.asked)
        if station.task_success():
            break
    assert station.task_success(), texts
    assert len(texts) == 5, texts  # the new plan's five motions (approach, grasp, lift, over, release)
    assert oracle.reach_counts()["retries"] == 0 and oracle.reach_counts()["replans"] == 1
    oracle.close()


def test_an_item_dropped_during_the_carry_is_picked_up_again():
    # Out of the hand straight below where it was held (nearer than the 3 cm that calls an item
    # moved), the oracle would go on carrying an empty hand to the tray.
    station, env, oracle = _started("oracle", "instructor-dropped")
    fruit = station.variation.target[0]
    for _ in range(3):  # above the fruit, grasp, lift: the fruit in the hand
        _told_and_done(station, env, oracle)
    obs = env.observe()
    oracle.before_step(obs, env.goal)  # over the tray, the fruit still held
    carry = oracle.asked
    assert not carry.gripper_open and station.task.holding(station, fruit)
    X = station.body_pose(fruit)
    X[2, 3] = station.body_pose(fruit)[2, 3] - 0.12  # it slips out, down onto the table
    station.set_body_pose(fruit, X)
    station.advance(0.5)
    assert not station.task.holding(station, fruit)
    oracle.executed(obs, Waypoint.from_pose(obs.X_BaseEE, gripper_open=False, ignore_collision=False))  # it stayed
    oracle.before_step(env.observe(), env.goal)
    assert oracle.asked.gripper_open, "the next move goes back above the fruit, open"
    assert np.linalg.norm(oracle.asked.position[:2] - station.body_pose(fruit)[:2, 3]) < 0.01
    oracle.close()


def test_a_grasp_that_shut_on_nothing_is_asked_again_from_above_the_item():
    # Closed 5 cm above the banana, the fingers met nothing; the oracle asked the shut hand down a
    # little "to carry the banana to the green tray", and the actor, holding nothing, carried on.
    station, env, oracle = _started("oracle", "instructor-shut")
    fruit = station.variation.target[0]
    _told_and_done(station, env, oracle)  # above the banana
    obs = env.observe()
    oracle.before_step(obs, env.goal)
    grasp = oracle.asked
    assert not grasp.gripper_open
    high = dataclasses.replace(grasp, position=grasp.position + np.array([0.0, 0.0, 0.05]))
    station.arm.execute(high)
    oracle.executed(obs, high)
    assert not station.task.holding(station, fruit)
    oracle.before_step(env.observe(), env.goal)
    assert oracle.asked.gripper_open and oracle.asked.position[2] > grasp.position[2] + 0.05, oracle.asked
    oracle.close()
