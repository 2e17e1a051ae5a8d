import dataclasses

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from actor_synth import CUBE_M, synthetic_observation
from racer_real.actor import ActorPolicy, format_language
from racer_real.actor.data import collate, sample_from_observation, samples_from_episodes, stage_two_sample
from racer_real.actor.inputs import ActorInputs
from racer_real.actor.model import MultiViewTransformer
from racer_real.actor.policy import least_turn, mean_rotation
from racer_real.contracts import Policy, Waypoint
from racer_real.dataset.schema import Episode, EpisodeInfo, Instructions, Step, TransitionType
from racer_real.errors import ConfigError, DatasetError


@pytest.fixture
def policy(ci_config, minilm):
    torch.manual_seed(0)
    return ActorPolicy(ci_config, MultiViewTransformer(ci_config, minilm.dim), minilm)


def test_predict_and_predict_batch_agree(policy):
    a, b = synthetic_observation((0.6, 0.1), (0.4, -0.2)), synthetic_observation((0.35, 0.25), (0.7, -0.1))
    wa = policy.predict(a, "touch the red cube", "move above the red cube")
    wb = policy.predict(b, "touch the blue cube", "go to the blue one")
    assert isinstance(wa, Waypoint) and isinstance(policy, Policy)
    assert policy.config.bounds.contains(wa.position, margin_m=0.25)
    batch = policy.predict_batch([a, b], ["touch the red cube", "touch the blue cube"],
                                 ["move above the red cube", "go to the blue one"])
    for single, batched in zip((wa, wb), batch):
        assert np.allclose(single.position, batched.position, atol=1e-3)
    # The logits behind them agree too: cloud padding and language padding are masked. (An untrained
    # model's rotation logits are nearly flat, so their argmax alone could flip on float noise.)
    samples = [sample_from_observation(o, g, "x", wa, policy.config.bounds, policy.config.voxel_m)
               for o, g in ((a, "red"), (b, "a much longer goal that pads the other text"))]
    with torch.no_grad():
        both = policy.model(**policy.inputs.model_inputs(collate(samples, 10_000, with_targets=False)))
        one = policy.model(**policy.inputs.model_inputs(collate(samples[:1], 10_000, with_targets=False)))
    for key in one:
        assert torch.allclose(one[key][0], both[key][0], atol=1e-4), key
    with pytest.raises(ValueError, match="as many goals"):
        policy.predict_batch([a], [], [])


def test_a_request_keeps_its_points_whatever_it_is_batched_with(ci_config, minilm):
    """The server batches the robots' requests as they come: a cloud above max_points keeps the same
    subsample, so one observation gives one answer alone or behind another."""
    a, b = synthetic_observation((0.6, 0.1), (0.4, -0.2)), synthetic_observation((0.35, 0.25), (0.7, -0.1))
    target = Waypoint(position=(0.5, 0.0, 0.1), quat_xyzw=(0.0, 0.0, 0.0, 1.0), gripper_open=True,
                      ignore_collision=False)
    samples = [sample_from_observation(o, "g", "i", target, ci_config.bounds, ci_config.voxel_m) for o in (a, b)]
    few = min(len(s.points) for s in samples) // 2
    alone = collate(samples[1:], few, with_targets=False, seed_each=0)
    behind = collate(samples, few, with_targets=False, seed_each=0)
    assert torch.equal(alone.points[0], behind.points[1][behind.valid[1]])
    shared = collate(samples, few, torch.Generator().manual_seed(0), with_targets=False)  # training's
    assert not torch.equal(alone.points[0], shared.points[1][shared.valid[1]])
    torch.manual_seed(0)
    policy = ActorPolicy(dataclasses.replace(ci_config, max_points=few), MultiViewTransformer(ci_config, minilm.dim),
                         minilm)
    single = policy.predict(b, "g", "i")
    batched = policy.predict_batch([a, b], ["g", "g"], ["i", "i"])[1]
    assert np.allclose(single.position, batched.position, atol=1e-5)
    assert np.allclose(single.quat_xyzw, batched.quat_xyzw, atol=1e-5)


def test_samples_from_episode_steps(ci_config):
    obs = synthetic_observation((0.6, 0.1), (0.4, -0.2))
    target = Waypoint(position=[0.6, 0.1, CUBE_M], quat_xyzw=[1, 0, 0, 0], gripper_open=False, ignore_collision=False)
    steps = [
        Step.from_observation(obs, target, instructions=Instructions(heuristic="move down", rich="reach the red cube")),
        Step.from_observation(obs, target, transition_type=TransitionType.PERTURBATION,
                              instructions=Instructions(heuristic="move left")),
        Step.from_observation(obs, target, transition_type=TransitionType.RECOVERY,
                              instructions=Instructions(heuristic="move back right")),
        Step.from_observation(obs, None),
    ]
    episode = Episode(info=EpisodeInfo(task="touch", goal="touch the red cube"), steps=steps)
    samples = samples_from_episodes([episode], ci_config.bounds, voxel_m=0.01)
    assert [s.language for s in samples] == [format_language("touch the red cube", "reach the red cube"),
                                             format_language("touch the red cube", "move back right")]
    red = samples[0].points[np.all(samples[0].colors > [0.8, -1, -1], axis=1) & (samples[0].colors[:, 1] < 0.2)]
    assert np.allclose(red.mean(0)[:2], [0.6, 0.1], atol=0.01)  # the cloud is in the base frame
    assert np.allclose(red[:, 2].mean(), CUBE_M, atol=0.005)
    bare = Episode(info=episode.info, steps=[Step.from_observation(obs, target)])
    with pytest.raises(DatasetError, match="annotate"):
        samples_from_episodes([bare], ci_config.bounds, voxel_m=0.01)


def _two_stage(config, half_m=0.1):
    stage_two = dataclasses.replace(config, name="ci_stage_two", bounds_lower=(-half_m,) * 3,
                                    bounds_upper=(half_m,) * 3, voxel_m=0.005)
    return dataclasses.replace(config, stage_two=stage_two)


def test_stage_two_sample_is_the_cloud_around_the_centre_moved_to_the_origin(ci_config):
    config = _two_stage(ci_config)
    obs = synthetic_observation((0.6, 0.1), (0.4, -0.2))
    target = Waypoint(position=[0.62, 0.1, CUBE_M], quat_xyzw=[1, 0, 0, 0], gripper_open=False, ignore_collision=False)
    centre = np.array([0.6, 0.1, CUBE_M / 2])
    crop = stage_two_sample(obs, "g", "i", target, centre, config.bounds, config.stage_two, training=False)
    assert np.all(np.abs(crop.points) <= 0.1 + 1e-6)  # inference: exactly the stage's bounds
    red = crop.points[(crop.colors[:, 0] > 0.8) & (crop.colors[:, 1] < 0.2)]
    assert np.allclose(red.mean(0)[:2], [0.0, 0.0], atol=0.01)  # the red cube sat at the centre
    assert not np.any((crop.colors[:, 2] > 0.8) & (crop.colors[:, 0] < 0.2))  # the blue one is 25 cm away
    assert np.allclose(crop.target.position, [0.02, 0.0, CUBE_M / 2])
    assert np.allclose(crop.X_BaseEE[:3, 3], np.asarray(obs.X_BaseEE)[:3, 3] - centre)
    # Training keeps every point the augmentation can move into the bounds: a wider crop.
    wide = stage_two_sample(obs, "g", "i", target, centre, config.bounds, config.stage_two, training=True)
    assert len(wide.points) > len(crop.points)
    assert np.abs(wide.points[:, :2]).max() > 0.1 * np.sqrt(2)
    # Nothing of the scene around the centre: no sample (the first stage's answer stands).
    assert stage_two_sample(obs, "g", "i", target, [0.5, 0.0, 0.6], config.bounds, config.stage_two,
                            training=False) is None


def test_two_stage_policy_takes_position_and_rotation_from_stage_two_or_one_of_them(ci_config, minilm):
    config = _two_stage(ci_config)
    torch.manual_seed(0)
    first = MultiViewTransformer(config, minilm.dim)
    second = MultiViewTransformer(config.stage_two, minilm.dim)
    obs = synthetic_observation((0.6, 0.1), (0.4, -0.2))
    coarse = ActorPolicy(dataclasses.replace(config, stage_two=None), first, minilm).predict(obs, "g", "i")
    refined = ActorPolicy(config, first, minilm, stage_two=second).predict(obs, "g", "i")

    crop = stage_two_sample(obs, "g", "i", coarse, coarse.position, config.bounds, config.stage_two, training=False)
    inputs = ActorInputs(config.stage_two, minilm)
    with torch.no_grad():
        out = second(**inputs.model_inputs(collate([crop], config.stage_two.max_points, with_targets=False)))
    expected = inputs.waypoints(out)[0]
    centre = np.clip(coarse.position, config.bounds.lower, config.bounds.upper)
    assert np.allclose(refined.position, expected.position + centre, atol=1e-5)
    assert np.allclose(refined.quat_xyzw, expected.quat_xyzw)
    assert (refined.gripper_open, refined.ignore_collision) == (coarse.gripper_open, coarse.ignore_collision)
    assert not np.allclose(coarse.quat_xyzw, expected.quat_xyzw, atol=1e-3)  # the checks below can fail
    rotation = ActorPolicy(config, first, minilm, stage_two=second, stage_two_answers="rotation").predict(obs, "g", "i")
    assert np.array_equal(rotation.position, coarse.position) and np.allclose(rotation.quat_xyzw, expected.quat_xyzw)
    position = ActorPolicy(config, first, minilm, stage_two=second, stage_two_answers="position").predict(obs, "g", "i")
    assert np.allclose(position.position, refined.position) and np.array_equal(position.quat_xyzw, coarse.quat_xyzw)
    shift = np.abs(refined.position - coarse.position).max()
    assert shift > 1e-4  # stage two moved it: the two checks below tell the limit apart
    held = ActorPolicy(config, first, minilm, stage_two=second, stage_two_max_shift_m=shift / 2).predict(obs, "g", "i")
    assert np.array_equal(held.position, coarse.position) and np.allclose(held.quat_xyzw, expected.quat_xyzw)
    let = ActorPolicy(config, first, minilm, stage_two=second, stage_two_max_shift_m=shift * 2).predict(obs, "g", "i")
    assert np.allclose(let.position, refined.position)
    # A stage two trained on the approaches refines only the steps whose first-stage target lies
    # that far across the table from the gripper; the others keep stage one's answer.
    across = np.linalg.norm(coarse.position[:2] - np.asarray(obs.X_BaseEE)[:2, 3])
    carrying = dataclasses.replace(obs, gripper_open=False)  # the same move with something in hand
    first_only = ActorPolicy(dataclasses.replace(config, stage_two=None), first, minilm)
    carried = first_only.predict(carrying, "g", "i")
    assert obs.gripper_open and np.linalg.norm(carried.position[:2] - np.asarray(obs.X_BaseEE)[:2, 3]) > across / 2
    tilt = np.degrees(np.arccos(-Rotation.from_quat(coarse.quat_xyzw).as_matrix()[2, 2]))
    assert 1 < tilt < 179  # the untrained stage one's answer points neither straight down nor up
    for refine_m, observation, max_tilt, expected_answer in (
            (across / 2, obs, 180, refined), (across * 2, obs, 180, coarse), (across / 2, carrying, 180, carried),
            (across / 2, obs, tilt + 1, refined), (across / 2, obs, tilt - 1, coarse)):
        two = dataclasses.replace(config.stage_two, refine_open_approaches_m=refine_m, refine_max_tilt_deg=max_tilt)
        answer = ActorPolicy(dataclasses.replace(config, stage_two=two), first, minilm, stage_two=second).predict(
            observation, "g", "i")
        assert np.allclose(answer.position, expected_answer.position) and np.allclose(
            answer.quat_xyzw, expected_answer.quat_xyzw)
    # With refine_closed_moves the carry is refined too, its position only: the grasp set the yaw.
    two = dataclasses.replace(config.stage_two, refine_open_approaches_m=across * 2, refine_closed_moves=True)
    closed = ActorPolicy(dataclasses.replace(config, stage_two=two), first, minilm, stage_two=second)
    crop = stage_two_sample(carrying, "g", "i", carried, carried.position, config.bounds, config.stage_two,
                            training=False)
    with torch.no_grad():
        out = second(**inputs.model_inputs(collate([crop], config.stage_two.max_points, with_targets=False)))
    fine = inputs.waypoints(out)[0].position + np.clip(carried.position, config.bounds.lower, config.bounds.upper)
    answer = closed.predict(carrying, "g", "i")
    assert np.allclose(answer.position, fine, atol=1e-5) and not np.allclose(fine, carried.position, atol=1e-4)
    assert np.array_equal(answer.quat_xyzw, carried.quat_xyzw)
    far = closed.predict(obs, "g", "i")  # the open gripper's step is no approach this far: stage one's
    assert np.allclose(far.position, coarse.position) and np.allclose(far.quat_xyzw, coarse.quat_xyzw)
    # Test-time augmentation of stage two's crop: its copies count, one observation gives one answer.
    voted = ActorPolicy(config, first, minilm, stage_two=second, stage_two_augmentations=5)
    answer = voted.predict(obs, "g", "i")
    assert not np.allclose(answer.quat_xyzw, refined.quat_xyzw, atol=1e-3)
    again = voted.predict(obs, "g", "i")
    assert np.array_equal(answer.position, again.position) and np.array_equal(answer.quat_xyzw, again.quat_xyzw)
    assert np.abs(answer.position - refined.position).max() < 0.1  # the copies are moved back into place
    with pytest.raises(ConfigError, match="stage_two_augmentations"):
        ActorPolicy(config, first, minilm, stage_two=second, stage_two_augmentations=0)
    with pytest.raises(ConfigError, match="stage_two_answers"):
        ActorPolicy(config, first, minilm, stage_two=second, stage_two_answers="heatmap")
    with pytest.raises(ConfigError, match="needs its stage_two model"):
        ActorPolicy(config, first, minilm)


def test_closed_moves_of_an_empty_gripper_go_to_the_closed_refiner_the_rest_to_stage_two(ci_config, minilm):
    config = _two_stage(ci_config)
    torch.manual_seed(0)
    first = MultiViewTransformer(config, minilm.dim)
    second, third = (MultiViewTransformer(config.stage_two, minilm.dim) for _ in range(2))
    obs = synthetic_observation((0.6, 0.1), (0.4, -0.2))
    one = ActorPolicy(dataclasses.replace(config, stage_two=None), first, minilm)
    across = np.linalg.norm(one.predict(obs, "g", "i").position[:2] - np.asarray(obs.X_BaseEE)[:2, 3])
    approaches = dataclasses.replace(config.stage_two, refine_open_approaches_m=across / 2)
    presses = dataclasses.replace(approaches, refine_closed_moves=True, refine_closed_below_width_m=0.005)
    both = ActorPolicy(dataclasses.replace(config, stage_two=approaches, stage_two_closed=presses), first, minilm,
                       stage_two=second, stage_two_closed=third)
    alone = {key: ActorPolicy(dataclasses.replace(config, stage_two=stage), first, minilm, stage_two=model)
             for key, stage, model in (("approach", approaches, second), ("press", presses, third))}
    pressing = dataclasses.replace(obs, gripper_open=False, gripper_width_m=0.001)
    holding = dataclasses.replace(obs, gripper_open=False, gripper_width_m=0.03)
    for observation, answered_by in ((obs, alone["approach"]), (pressing, alone["press"]), (holding, one)):
        answer, expected = both.predict(observation, "g", "i"), answered_by.predict(observation, "g", "i")
        assert np.allclose(answer.position, expected.position, atol=1e-6)
        assert np.allclose(answer.quat_xyzw, expected.quat_xyzw)
    # the two refiners answer apart: each check above can fail
    assert not np.allclose(alone["press"].predict(pressing, "g", "i").position,
                           ActorPolicy(dataclasses.replace(config, stage_two=presses), first, minilm,
                                       stage_two=second).predict(pressing, "g", "i").position, atol=1e-4)
    with pytest.raises(ConfigError, match="needs its stage_two_closed model"):
        ActorPolicy(both.config, first, minilm, stage_two=second)


def test_mean_rotation_turns_half_turned_answers_back_before_averaging():
    reference = Rotation.from_euler("xyz", [180, 0, 30], degrees=True)
    near = [reference * Rotation.from_euler("z", d, degrees=True) for d in (-4, 4, -2, 2)]
    half_turned = [r * Rotation.from_euler("z", 180, degrees=True) if i < 3 else r for i, r in enumerate(near)]
    others = np.stack([r.as_quat() for r in half_turned])
    assert (mean_rotation(reference.as_quat(), others).inv() * reference).magnitude() < np.radians(0.5)
    naive = Rotation.from_quat(np.concatenate([reference.as_quat()[None], others])).mean()
    assert (naive.inv() * reference).magnitude() > np.radians(90)  # the plain mean: the other grasp, mostly


def test_test_time_augmentation_is_per_request_and_deterministic(ci_config, minilm):
    torch.manual_seed(0)
    model = MultiViewTransformer(ci_config, minilm.dim)
    plain = ActorPolicy(ci_config, model, minilm)
    tta = ActorPolicy(ci_config, model, minilm, augmentations=5)
    a, b = synthetic_observation((0.6, 0.1), (0.4, -0.2)), synthetic_observation((0.35, 0.25), (0.7, -0.1))
    one = tta.predict(a, "touch the red cube", "move above the red cube")
    assert np.array_equal(one.position, tta.predict(a, "touch the red cube", "move above the red cube").position)
    both = tta.predict_batch([a, b], ["touch the red cube", "g"], ["move above the red cube", "i"])
    assert np.allclose(both[0].position, one.position, atol=1e-3)  # another robot's request changes nothing
    base = plain.predict(a, "touch the red cube", "move above the red cube")
    assert not np.allclose(one.position, base.position, atol=1e-4)  # the copies did count
    assert (one.gripper_open, one.ignore_collision) == (base.gripper_open, base.ignore_collision)
    assert ci_config.bounds.contains(one.position, margin_m=0.25)
    with pytest.raises(ConfigError, match="augmentations"):
        ActorPolicy(ci_config, model, minilm, augmentations=0)


def test_least_turn_answers_the_half_turn_that_moves_the_wrist_less(ci_config, minilm):
    current = Rotation.from_euler("xyz", [180, 0, 80], degrees=True)
    far = current * Rotation.from_euler("z", 170, degrees=True)  # the same grasp as 10 degrees the other way
    chosen = Rotation.from_quat(least_turn(far.as_quat(), current.as_matrix()))
    assert abs((current.inv() * chosen).magnitude() - np.radians(10)) < 1e-9
    assert (chosen.inv() * far * Rotation.from_euler("z", 180, degrees=True)).magnitude() < 1e-9
    near = current * Rotation.from_euler("z", 30, degrees=True)
    kept = Rotation.from_quat(least_turn(near.as_quat(), current.as_matrix()))
    assert (kept.inv() * near).magnitude() < 1e-9  # already the nearer one: left as it is
    # Through the policy: the answer is the model's or its half turn, whichever is nearer the arm.
    torch.manual_seed(0)
    model = MultiViewTransformer(ci_config, minilm.dim)
    plain, turned = ActorPolicy(ci_config, model, minilm), ActorPolicy(ci_config, model, minilm, least_turn=True)
    for yaw in (0, 90, 180, 270):
        obs = synthetic_observation((0.6, 0.1), (0.4, -0.2))
        X = obs.X_BaseEE.copy()
        X[:3, :3] = Rotation.from_euler("xyz", [180, 0, yaw], degrees=True).as_matrix()
        obs = dataclasses.replace(obs, X_BaseEE=X)
        a = plain.predict(obs, "touch the red cube", "move above the red cube")
        b = turned.predict(obs, "touch the red cube", "move above the red cube")
        arm = Rotation.from_matrix(X[:3, :3])
        qa, qb = Rotation.from_quat(a.quat_xyzw), Rotation.from_quat(b.quat_xyzw)
        assert np.allclose(a.position, b.position)
        half = Rotation.from_euler("z", 180, degrees=True)
        assert min((qb.inv() * qa).magnitude(), (qb.inv() * qa * half).magnitude()) < 1e-6
        assert (arm.inv() * qb).magnitude() <= (arm.inv() * qa).magnitude() + 1e-9
