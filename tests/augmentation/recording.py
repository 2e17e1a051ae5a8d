"""Record scripted-expert episodes through DrakeStation + EpisodeWriter (the recorder's job, done
here directly so these tests do not depend on it)."""

from __future__ import annotations

from racer_real.dataset import EpisodeInfo, EpisodeStore, Step


def record_expert(station, store: EpisodeStore, seed: int, variation: int | None = None) -> str:
    station.reset(seed=seed, variation=variation)
    info = EpisodeInfo(task=station.task.name, goal=station.variation.goal, variation=station.variation.index,
                       domain="sim", calibration_ref="sim:ground_truth", seed=seed,
                       scene_objects=tuple(station.task.scene_objects(station)))
    keyframes = station.expert_keyframes()
    with store.writer(info) as writer:
        for waypoint in keyframes:
            writer.add_step(Step.from_observation(station.observe(), waypoint))
            station.arm.execute(waypoint)
        writer.add_step(Step.from_observation(station.observe(), None))
        assert station.task_success(), f"the expert failed {station.task.name} seed {seed}"
        return writer.commit()
