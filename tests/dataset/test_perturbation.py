"""Perturbation samples obey the paper's bounds, over many samples, and are reproducible."""

import math

import numpy as np
import pytest

from racer_real.contracts import SceneBounds
from racer_real.dataset.keyframes import CrucialKind, find_crucial_keyframes
from racer_real.errors import ConfigError
from racer_real.perturbation import HoleNoise, PerturbationConfig, PerturbationSampler
from test_keyframes import PICK_AND_PLACE

N = 1500


def _samples(config, kind, seed=0, n=N):
    sampler = PerturbationSampler(config, np.random.default_rng(seed))
    crucial = next(c for c in sampler.crucial_keyframes(PICK_AND_PLACE) if c.kind is kind)
    return crucial, [sampler.sample(crucial, PICK_AND_PLACE) for _ in range(n)]


def _common_checks(config, samples):
    for s in samples:
        assert config.bounds.contains(s.mistake.position)
        assert not (s.position_offset_m < 0.01 and s.rotation_offset_deg < 5.0)  # near-expert ones are redrawn
        assert s.recovery[-1] is s.expert


def test_hole_noise_bounds():
    rng = np.random.default_rng(0)
    gauss = HoleNoise(sigma=0.033, lower=0.01, upper=0.10).sample(rng, 30_000)
    assert np.all((np.abs(gauss) >= 0.01) & (np.abs(gauss) < 0.10))
    assert 0.4 < np.mean(gauss > 0) < 0.6
    uniform = HoleNoise(lower=math.pi / 10, upper=math.pi / 3).sample(rng, 30_000)
    assert np.all((np.abs(uniform) >= math.pi / 10) & (np.abs(uniform) < math.pi / 3))
    # magnitude uniform over [pi/10, pi/3): its mean sits in the middle
    assert abs(np.abs(uniform).mean() - (math.pi / 10 + math.pi / 3) / 2) < 0.01


def test_alignment_samples():
    config = PerturbationConfig()
    crucial, samples = _samples(config, CrucialKind.ALIGNMENT)
    expert, target = PICK_AND_PLACE[crucial.index], PICK_AND_PLACE[crucial.target_index]
    axis = (target.position - expert.position) / np.linalg.norm(target.position - expert.position)
    _common_checks(config, samples)
    modes = [s.mode for s in samples]
    for mode in ("rotation", "translation", "rotation+translation"):
        assert abs(modes.count(mode) / N - 1 / 3) < 0.05, mode
    in_plane = 0
    for s in samples:
        assert len(s.recovery) == 1 and s.mistake.ignore_collision is False
        assert s.mistake.gripper_open == expert.gripper_open
        offset = s.mistake.position - expert.position
        if "rotation" in s.mode:
            assert 18.0 - 1e-6 <= s.rotation_offset_deg <= 60.0 + 1e-6
        else:
            assert s.rotation_offset_deg < 1e-6
        if "translation" not in s.mode:
            assert np.allclose(offset, 0)
            continue
        if abs(np.dot(offset, axis)) < 1e-12:
            in_plane += 1  # projected onto the plane perpendicular to the approach
            assert np.linalg.norm(offset) < math.sqrt(3) * 0.10
        else:
            assert np.all((np.abs(offset) >= 0.01 - 1e-12) & (np.abs(offset) < 0.10))
    translated = sum("translation" in m for m in modes)
    assert 0.4 < in_plane / translated < 0.6


def test_rotation_is_about_the_approach_axis():
    crucial, samples = _samples(PerturbationConfig(), CrucialKind.ALIGNMENT, n=200)
    from racer_real.contracts import quat_xyzw_to_matrix
    expert, target = PICK_AND_PLACE[crucial.index], PICK_AND_PLACE[crucial.target_index]
    axis = (target.position - expert.position) / np.linalg.norm(target.position - expert.position)
    for s in samples:
        if "rotation" in s.mode:
            R = quat_xyzw_to_matrix(s.mistake.quat_xyzw) @ quat_xyzw_to_matrix(expert.quat_xyzw).T
            assert np.allclose(R @ axis, axis, atol=1e-9)  # the axis is left where it was


def test_grasp_samples():
    config = PerturbationConfig()
    crucial, samples = _samples(config, CrucialKind.GRASP)
    grasp, alignment = PICK_AND_PLACE[crucial.index], PICK_AND_PLACE[crucial.reference_index]
    approach = alignment.position - grasp.position
    length = np.linalg.norm(approach)
    _common_checks(config, samples)
    plane = 0
    for s in samples:
        offset = s.mistake.position - grasp.position
        along = np.dot(offset, approach) / length
        assert 0.2 * length - 1e-9 <= along < 0.5 * length  # pulled back toward the alignment point
        across = np.linalg.norm(offset - along * approach / length)
        if s.mode == "interpolation+plane":
            plane += 1
            assert 0.03 - 1e-9 <= across < math.sqrt(3) * 0.05
        else:
            assert across < 1e-9
        assert s.mistake.gripper_open is False and np.allclose(s.mistake.quat_xyzw, grasp.quat_xyzw)
        intermediate, back = s.recovery
        assert s.two_step and back is grasp
        # 2/4 - 3/4 of the way from the alignment keyframe down to the grasp, gripper still open
        frac = (alignment.position[2] - intermediate.position[2]) / (alignment.position[2] - grasp.position[2])
        assert 0.5 - 1e-9 <= frac < 0.75 and intermediate.gripper_open and not intermediate.ignore_collision
    assert 0.4 < plane / N < 0.6


def test_place_samples():
    config = PerturbationConfig()
    crucial, samples = _samples(config, CrucialKind.PLACE)
    place, alignment = PICK_AND_PLACE[crucial.index], PICK_AND_PLACE[crucial.reference_index]
    _common_checks(config, samples)
    fractions = []
    for s in samples:
        f = np.dot(s.mistake.position - place.position, alignment.position - place.position) \
            / np.linalg.norm(alignment.position - place.position) ** 2
        assert 0.2 - 1e-9 <= f < 0.8
        assert np.allclose(s.mistake.position, place.position + f * (alignment.position - place.position))
        assert s.mistake.gripper_open is False and len(s.recovery) == 1
        fractions.append(f)
    assert abs(np.mean(fractions) - 0.5) < 0.02


def test_resampled_until_inside_bounds():
    tight = SceneBounds(lower=(0.47, 0.07, 0.0), upper=(0.53, 0.13, 0.6))  # +-3 cm around the alignment point
    config = PerturbationConfig(bounds=tight)
    _, samples = _samples(config, CrucialKind.ALIGNMENT, n=300)
    assert all(tight.contains(s.mistake.position) for s in samples)
    assert max(s.attempts for s in samples) > 1  # some draws landed outside and were redrawn
    impossible = PerturbationConfig(bounds=SceneBounds(lower=(0.499, 0.099, 0.0), upper=(0.501, 0.101, 0.6)),
                                    alignment_mode_weights=(0, 1, 0), max_attempts=50)
    with pytest.raises(ConfigError, match="50 fell outside the bounds"):
        _samples(impossible, CrucialKind.ALIGNMENT, n=1)
    # Draws that all stay too close to the expert are named as such, not blamed on the bounds.
    timid = PerturbationConfig(min_position_change_m=5.0, min_rotation_change_deg=179.0, max_attempts=20)
    with pytest.raises(ConfigError, match=r"draws: 20 moved less than 5.0 m"):
        _samples(timid, CrucialKind.PLACE, n=1)


def test_deterministic_for_a_generator():
    config = PerturbationConfig()
    a = PerturbationSampler(config, np.random.default_rng(42)).sample_all(PICK_AND_PLACE, per_keyframe=5)
    b = PerturbationSampler(config, np.random.default_rng(42)).sample_all(PICK_AND_PLACE, per_keyframe=5)
    c = PerturbationSampler(config, np.random.default_rng(43)).sample_all(PICK_AND_PLACE, per_keyframe=5)
    assert len(a) == 4 * 5
    assert all(np.array_equal(x.mistake.to_array(), y.mistake.to_array()) for x, y in zip(a, b))
    assert not all(np.array_equal(x.mistake.to_array(), y.mistake.to_array()) for x, y in zip(a, c))


def test_task_overrides():
    config = PerturbationConfig(task_overrides={"close_jar": {"rotate_alignment": False,
                                                              "alignment_translation": {"sigma": 0.02}}})
    jar = config.for_task("close_jar")
    assert jar.alignment_translation == HoleNoise(sigma=0.02, lower=0.01, upper=0.10)
    assert config.for_task("open_drawer") is config
    _, samples = _samples(jar, CrucialKind.ALIGNMENT, n=200)
    assert {s.mode for s in samples} == {"translation"}  # round target: no rotation mistakes
    with pytest.raises(ConfigError, match="did you mean 'rotate_alignment'"):
        PerturbationConfig(task_overrides={"close_jar": {"rotate_alignmnt": False}})
    with pytest.raises(ConfigError, match="lower < upper"):
        PerturbationConfig(grasp_translation=HoleNoise(sigma=0.3, lower=0.05, upper=0.03))
    assert find_crucial_keyframes(PICK_AND_PLACE, jar.crucial)  # the crucial rules travel with the config


def test_pushes_end_past_a_scene_object_on_the_line_from_the_previous_keyframe():
    objects = [np.array([0.45, -0.10, 0.04]), np.array([0.60, 0.20, 0.0])]
    config = PerturbationConfig(push_probability=0.6)
    sampler = PerturbationSampler(config, np.random.default_rng(0))
    crucial = next(c for c in sampler.crucial_keyframes(PICK_AND_PLACE) if c.kind is CrucialKind.GRASP)
    start = PICK_AND_PLACE[crucial.index - 1]
    samples = [sampler.sample(crucial, PICK_AND_PLACE, objects=objects) for _ in range(600)]
    pushes = [s for s in samples if s.mode == "push"]
    assert abs(len(pushes) / len(samples) - 0.6) < 0.06
    aimed = [0, 0]
    for s in pushes:
        p = s.mistake.position
        assert s.mistake.ignore_collision is True and len(s.recovery) == 1 and s.recovery[0] is s.expert
        assert config.bounds.contains(p) and p[2] >= config.push_min_height_m - 1e-12
        # beyond one of the objects, on the line from the previous keyframe through it
        for k, o in enumerate(objects):
            heading = (o[:2] - start.position[:2]) / np.linalg.norm(o[:2] - start.position[:2])
            past = p[:2] - o[:2]
            if np.linalg.norm(past - np.dot(past, heading) * heading) < 1e-9:
                assert 0.06 - 1e-9 <= np.dot(past, heading) < 0.20 and p[2] == max(o[2], 0.03)
                aimed[k] += 1
    assert sum(aimed) == len(pushes) and min(aimed) > 0.3 * len(pushes)
    # the grasps that are not pushes keep their two-step recovery; no objects: the paper's mistakes
    assert all(s.two_step for s in samples if s.mode != "push")
    plain = PerturbationSampler(config, np.random.default_rng(0))
    assert all(plain.sample(crucial, PICK_AND_PLACE).mode != "push" for _ in range(100))
    # pushes off draw nothing extra: the paper's random stream is unchanged by passing objects
    a = PerturbationSampler(PerturbationConfig(), np.random.default_rng(5)).sample(crucial, PICK_AND_PLACE)
    b = PerturbationSampler(PerturbationConfig(), np.random.default_rng(5)).sample(crucial, PICK_AND_PLACE,
                                                                                  objects=objects)
    assert np.array_equal(a.mistake.to_array(), b.mistake.to_array())
    with pytest.raises(ConfigError, match="push_past_m"):
        PerturbationConfig(push_past_m=(0.2, 0.1))
