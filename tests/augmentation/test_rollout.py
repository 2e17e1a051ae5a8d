"""Rollouts in the twin: a one-step and a two-step recovery succeed; rollout-level sample bounds."""

import dataclasses

import numpy as np

from racer_real.augmentation.config import AugmentConfig
from racer_real.augmentation.rollout import Outcome, augmented_steps, roll_out
from racer_real.dataset import Episode, TransitionType
from racer_real.dataset.keyframes import CrucialKind
from racer_real.dataset.schema import rotation_angle_deg
from racer_real.perturbation import Perturbation, PerturbationSampler

CONFIG = AugmentConfig()


def _crucial(sampler, episode, kind):
    return next(c for c in sampler.crucial_keyframes(episode.keyframes()) if c.kind is kind)


def test_samples_for_a_recorded_demo_obey_their_bounds(fruit_station, fruit_demo, rng):
    _, episode = fruit_demo
    bounds = fruit_station.scenario.bounds
    config = dataclasses.replace(CONFIG.perturbation, bounds=bounds)
    sampler = PerturbationSampler(config, rng)
    keyframes = episode.keyframes()
    crucial = sampler.crucial_keyframes(keyframes)
    assert [c.kind for c in crucial] == [CrucialKind.ALIGNMENT, CrucialKind.GRASP, CrucialKind.ALIGNMENT,
                                         CrucialKind.PLACE]
    for c in crucial:
        for _ in range(200):
            p = sampler.sample(c, keyframes)
            assert bounds.contains(p.mistake.position)
            assert p.position_offset_m >= 0.01 or p.rotation_offset_deg >= 5.0
            assert p.recovery[-1] is keyframes[c.index]
            if c.kind is CrucialKind.GRASP:  # two-step: back off to 2/4-3/4 of the approach segment
                a, b = keyframes[c.index - 1].position, keyframes[c.index].position
                t = np.dot(p.recovery[0].position - a, b - a) / np.dot(b - a, b - a)
                assert 0.5 <= t < 0.75 and np.linalg.norm(a + t * (b - a) - p.recovery[0].position) < 1e-9
            else:
                assert len(p.recovery) == 1
            if c.kind is CrucialKind.PLACE:
                assert not p.mistake.gripper_open
            if c.kind is CrucialKind.ALIGNMENT:
                assert p.rotation_offset_deg < 1e-6 or 18.0 - 1e-6 <= p.rotation_offset_deg < 60.0 + 1e-6


def _check_stored(station, episode: Episode, rollout, expected_types):
    steps = augmented_steps(station, episode, rollout)
    i = rollout.perturbation.keyframe_index
    assert [s.transition_type for s in steps] == expected_types
    assert steps[i - 1].action is rollout.perturbation.mistake
    assert steps[i - 1].rgb is episode.steps[i - 1].rgb or np.array_equal(steps[i - 1].rgb, episode.steps[i - 1].rgb)
    assert steps[i].failure_reason.startswith("The gripper")
    assert steps[-1].action is None
    # The recovered state is the expert's keyframe again, and the render shows a changed scene.
    assert not np.array_equal(steps[i].rgb, episode.steps[i].rgb)
    return steps


def test_one_step_recovery_of_an_alignment_mistake(fruit_station, fruit_demo):
    _, episode = fruit_demo
    keyframes = episode.keyframes()
    expert = keyframes[1]  # above the fruit
    mistake = dataclasses.replace(expert, position=expert.position + [0.0, 0.05, 0.02])
    p = Perturbation(kind=CrucialKind.ALIGNMENT, keyframe_index=1, expert=expert, mistake=mistake, recovery=(expert,),
                     mode="translation", position_offset_m=float(np.linalg.norm([0.05, 0.02])),
                     rotation_offset_deg=0.0, attempts=1)
    rollout = roll_out(fruit_station, episode, p, CONFIG)
    assert rollout.outcome is Outcome.SUCCESS, rollout.detail
    assert "too far right" in rollout.new_steps[0].failure_reason
    n = len(episode.steps)
    steps = _check_stored(fruit_station, episode, rollout,
                          [TransitionType.PERTURBATION, TransitionType.RECOVERY] + [TransitionType.EXPERT] * (n - 1))
    assert np.linalg.norm(steps[2].X_BaseEE[:3, 3] - episode.steps[1].X_BaseEE[:3, 3]) < 0.01  # back on track


def test_two_step_recovery_of_a_grasp_mistake(fruit_station, fruit_demo, rng):
    _, episode = fruit_demo
    keyframes = episode.keyframes()
    sampler = PerturbationSampler(CONFIG.perturbation, rng)
    crucial = _crucial(sampler, episode, CrucialKind.GRASP)
    expert, above = keyframes[crucial.index], keyframes[crucial.index - 1]
    mistake = dataclasses.replace(expert, position=expert.position + 0.45 * (above.position - expert.position))  # closes on air
    p = Perturbation(kind=CrucialKind.GRASP, keyframe_index=crucial.index, expert=expert, mistake=mistake,
                     recovery=(sampler.intermediate((above, expert)), expert), mode="interpolation",
                     position_offset_m=float(np.linalg.norm(mistake.position - expert.position)),
                     rotation_offset_deg=rotation_angle_deg(mistake.quat_xyzw, expert.quat_xyzw), attempts=1)
    rollout = roll_out(fruit_station, episode, p, CONFIG)
    assert rollout.outcome is Outcome.SUCCESS, rollout.detail
    assert "too far up" in rollout.new_steps[0].failure_reason
    n = len(episode.steps)
    _check_stored(fruit_station, episode, rollout,
                  [TransitionType.EXPERT] * (crucial.index - 1)
                  + [TransitionType.PERTURBATION, TransitionType.INTERMEDIATE, TransitionType.RECOVERY]
                  + [TransitionType.EXPERT] * (n - crucial.index))


def test_a_push_through_the_scene_ends_in_a_stored_catastrophe(fruit_station, fruit_demo):
    """The ask-for-help data: a hand driven through a fruit and far past it sweeps the fruit away."""
    _, episode = fruit_demo
    config = dataclasses.replace(CONFIG, perturbation=dataclasses.replace(
        CONFIG.perturbation, bounds=fruit_station.scenario.bounds, push_probability=1.0, push_past_m=(0.35, 0.45)))
    sampler = PerturbationSampler(config.perturbation, np.random.default_rng(0))
    keyframes = episode.keyframes()
    fruit = [np.asarray(o.position) for o in episode.info.scene_objects if o.name in ("apple", "lemon", "banana")]
    crucial = _crucial(sampler, episode, CrucialKind.GRASP)  # from above the fruit: the hand runs low
    outcomes = []
    for _ in range(6):
        p = sampler.sample(crucial, keyframes, objects=fruit)
        assert p.mode == "push" and p.mistake.ignore_collision
        rollout = roll_out(fruit_station, episode, p, config)
        outcomes.append(rollout.outcome)
        if rollout.outcome is Outcome.CATASTROPHIC:
            break
    assert rollout.outcome is Outcome.CATASTROPHIC, outcomes
    assert rollout.catastrophe.kind in ("off_table", "out_of_reach") and rollout.catastrophe.body in (
        "apple", "lemon", "banana")
    steps = augmented_steps(fruit_station, episode, rollout)
    types = [s.transition_type for s in steps]
    assert types[crucial.index - 1] is TransitionType.PERTURBATION and types.count(TransitionType.CATASTROPHIC) == 1
    assert types[-1] is TransitionType.CATASTROPHIC  # the rollout ends there: nothing recovers from it
    assert steps[-1].action is None and steps[-1].failure_reason == rollout.catastrophe.reason
