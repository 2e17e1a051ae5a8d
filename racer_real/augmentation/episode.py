"""Augment one expert episode: per crucial keyframe, try up to N candidates and keep up to M."""

from __future__ import annotations

import dataclasses
import logging
import zlib
from typing import TYPE_CHECKING, Callable

import numpy as np

from racer_real.augmentation.config import AugmentConfig
from racer_real.augmentation.rollout import Outcome, Rollout, augmented_steps, describe, reset_variation, roll_out
from racer_real.contracts import Waypoint
from racer_real.dataset import Episode, EpisodeStore, TransitionType
from racer_real.errors import ConfigError
from racer_real.perturbation import PerturbationSampler

if TYPE_CHECKING:
    from racer_real.station.station import DrakeStation

logger = logging.getLogger(__name__)

META_KEY = "augmentation"  # episode meta of an augmented episode


def episode_rng(seed: int, episode_id: str) -> np.random.Generator:
    """One generator per source episode, independent of the order workers take them in."""
    return np.random.default_rng([seed, zlib.crc32(episode_id.encode())])


def recorded_in_twin(episode: Episode) -> bool:
    """Recorded in the Drake twin, in either of its domains (the twin's calibration refs start with
    "sim:"; a real camera's name its calibration file): such an episode can be rolled out again."""
    return episode.info.domain.value == "sim" or episode.info.calibration_ref.startswith("sim:")


def is_expert_demo(episode: Episode) -> bool:
    """A source for rollouts: a twin demo of only expert steps that is not itself derived."""
    return (episode.info.parent_id is None and recorded_in_twin(episode)
            and all(s.transition_type is TransitionType.EXPERT for s in episode.steps) and len(episode.steps) >= 2)


def candidate_key(episode_id: str, keyframe_index: int, candidate: int | str) -> str:
    return f"{episode_id}:{keyframe_index}:{candidate}"


def augment_episode(station: "DrakeStation", episode: Episode, out: EpisodeStore, config: AugmentConfig, *,
                    seed: int, source_store: str, existing_keys: frozenset[str] = frozenset(),
                    on_rollout: Callable[[Rollout], None] | None = None,
                    predict: Callable[[Episode, int], Waypoint] | None = None) -> dict:
    """Roll candidates out and write the kept (and catastrophic) ones into `out`; returns counts.

    `existing_keys` are candidates already in `out` from an interrupted run: they are rolled out
    again (so the random stream and the counts stay the same) but not written twice.
    `predict(episode, i)`: a policy's answer for keyframe i from the recorded step before it; when
    given, a wrong answer is one more candidate per crucial keyframe (`mode: policy`), rolled out
    before the sampled ones, with its own random stream and outside their quotas."""
    config = config.for_task(episode.task)
    p = config.perturbation
    p = dataclasses.replace(p, bounds=station.scenario.bounds) if p.bounds == type(p.bounds)() else p
    sampler = PerturbationSampler(p, episode_rng(seed, episode.episode_id))
    policy_sampler = PerturbationSampler(p, episode_rng(seed, f"{episode.episode_id}:policy"))
    keyframes = episode.keyframes()
    objects = [np.asarray(o.position, dtype=float) for o in episode.info.scene_objects]  # push targets
    variation = reset_variation(station, episode)
    summary = {"episode": episode.episode_id, "task": episode.task, "source_seed": episode.info.seed, "tried": 0,
               "kept": 0, "catastrophic": 0, "written": [], "by_outcome": {o.value: 0 for o in Outcome},
               "keyframes": [], "unperturbable": []}
    if predict is not None:
        summary["policy"] = {"asked": 0, "missed": 0, "kept": 0, "catastrophic": 0}

    def run(perturbation) -> Rollout:
        rollout = roll_out(station, episode, perturbation, config, variation)
        summary["tried"] += 1
        summary["by_outcome"][rollout.outcome.value] += 1
        if on_rollout is not None:
            on_rollout(rollout)
        return rollout

    def store(rollout: Rollout, index: int, candidate: int | str) -> None:
        key = candidate_key(episode.episode_id, index, candidate)
        if key in existing_keys:
            return
        steps = augmented_steps(station, episode, rollout)
        info = dataclasses.replace(episode.info, parent_id=episode.episode_id, meta={
            **episode.info.meta, META_KEY: {**describe(rollout), "candidate": candidate, "key": key,
                                            "source_store": source_store, "seed": seed}})
        with out.writer(info) as writer:
            for step in steps:
                writer.add_step(step)
            summary["written"].append(writer.commit())

    for crucial in sampler.crucial_keyframes(keyframes):
        if predict is not None:
            summary["policy"]["asked"] += 1
            mistake = policy_sampler.from_prediction(crucial, keyframes, predict(episode, crucial.index))
            if mistake is not None:
                summary["policy"]["missed"] += 1
                rollout = run(mistake)
                if rollout.outcome in (Outcome.SUCCESS, Outcome.CATASTROPHIC):
                    outcome = "kept" if rollout.outcome is Outcome.SUCCESS else "catastrophic"
                    summary["policy"][outcome] += 1
                    summary[outcome] += 1
                    store(rollout, crucial.index, "policy")
        kept = catastrophic = 0
        for k in range(p.candidates_per_keyframe):
            if kept >= p.keep_per_keyframe:
                break
            try:
                perturbation = sampler.sample(crucial, keyframes, objects=objects)
            except ConfigError as e:  # e.g. a closed-gripper "place" that no interpolation moves 1 cm
                logger.warning("%s keyframe %d (%s) cannot be perturbed, skipped: %s", episode.episode_id,
                               crucial.index, crucial.kind.value, e)
                summary["unperturbable"].append(crucial.index)
                break
            rollout = run(perturbation)
            store_it = (rollout.outcome is Outcome.SUCCESS or (rollout.outcome is Outcome.CATASTROPHIC and
                                                               catastrophic < config.keep_catastrophic_per_keyframe))
            if not store_it:
                continue
            if rollout.outcome is Outcome.SUCCESS:
                kept += 1
            else:
                catastrophic += 1
            store(rollout, crucial.index, k)
        summary["kept"] += kept
        summary["catastrophic"] += catastrophic
        summary["keyframes"].append({"index": crucial.index, "kind": crucial.kind.value, "kept": kept,
                                     "catastrophic": catastrophic})
        logger.debug("%s keyframe %d (%s): kept %d, catastrophic %d", episode.episode_id, crucial.index,
                    crucial.kind.value, kept, catastrophic)
    return summary
