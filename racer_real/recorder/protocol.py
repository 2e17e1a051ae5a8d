"""The recording protocol, shared by the twin and the real arm: a demo, then guided perturbations.

1. **Demo**: the operator demonstrates the task; every keyframe becomes an `expert` step (the
   observation at the previous keyframe + the action to this one), streamed into the store as
   it comes, the final keyframe a step without action. Kept only when the task succeeded.
2. **Perturbations** (RACER's failure-recovery data, DESIGN.md): the demo's crucial keyframes
   (alignment, grasp, place) are found, slots are spread over them, and for each slot a mistake
   is sampled (racer_real.perturbation). The scene is laid out again, the demo's keyframes are
   replayed up to the perturbed one, the operator brings the arm to the mistake, then recovers
   in one step (alignment, place: back to the expert keyframe) or two (grasp: an intermediate
   pose on the approach path, then the expert keyframe), and the rest of the demo is replayed.
   The rollout is an episode of its own whose `parent_id` is the demo; it is kept only when the
   task succeeds, otherwise a fresh mistake is drawn (up to `attempts_per_perturbation`).

What is stored is documented in docs/recording.md. Every random draw comes from a generator
seeded by (seed, task, demo index, slot, attempt), so a resumed run records the same episodes.
"""

from __future__ import annotations

import dataclasses
import logging
import zlib
from collections.abc import Mapping

import numpy as np

from racer_real.contracts import Observation, Waypoint
from racer_real.dataset import Episode, EpisodeInfo, EpisodeStore, Step, TransitionType
from racer_real.dataset.keyframes import CrucialKeyframe
from racer_real.errors import ConfigError, SafetyLimitError, UnreachableError
from racer_real.language.heuristic import failure_reason
from racer_real.perturbation import Perturbation, PerturbationConfig, PerturbationSampler
from racer_real.recorder.operator import EpisodeAborted, Operator, SceneSpec

logger = logging.getLogger(__name__)

META_KEY = "recorder"  # episode meta written by the recorder: {"role": "demo" | "perturbation", ...}
MOTION_REFUSALS = (UnreachableError, SafetyLimitError)  # a mistake the arm refuses is a failed attempt


@dataclasses.dataclass(frozen=True, kw_only=True)
class RecorderConfig:
    perturbations: int = 3  # perturbation rollouts per demo (the paper's real data: 3)
    attempts_per_perturbation: int = 5  # fresh mistakes tried for a slot before it is given up
    attempts_per_demo: int = 5  # twin: new scenes tried when the expert fails one (it does, now and then)
    perturbation: PerturbationConfig = PerturbationConfig()

    def __post_init__(self):
        if self.perturbations < 0:
            raise ConfigError(f"perturbations must be >= 0, got {self.perturbations}")
        if self.attempts_per_perturbation < 1 or self.attempts_per_demo < 1:
            raise ConfigError("attempts_per_perturbation and attempts_per_demo must be >= 1, got "
                              f"{self.attempts_per_perturbation} and {self.attempts_per_demo}")


def task_code(task: str) -> int:
    """A stable number for a task name (Python's hash() changes between processes)."""
    return zlib.crc32(task.encode())


def rng_for(seed: int, task: str, *indices: int) -> np.random.Generator:
    return np.random.default_rng([seed, task_code(task), *indices])


def scene_seed(seed: int, task: str, demo_index: int, attempt: int) -> int:
    """The twin's scene seed of a demo: the same for the same (seed, task, demo, attempt)."""
    return int(rng_for(seed, task, demo_index, attempt).integers(2**31 - 1))


def _step(observation: Observation, action: Waypoint | None, transition: TransitionType = TransitionType.EXPERT,
          reason: str = "", **meta) -> Step:
    return Step.from_observation(observation, action, transition_type=transition, failure_reason=reason, meta=meta)


def _with_meta(info: EpisodeInfo, **recorder_meta) -> EpisodeInfo:
    return dataclasses.replace(info, meta={**info.meta, META_KEY: recorder_meta})


# ---- 1. the demo ------------------------------------------------------------------------------

def record_demo(operator: Operator, store: EpisodeStore, scene: SceneSpec, **meta) -> str | None:
    """Record one demo; its episode id, or None when the task did not succeed (nothing is kept)."""
    info = _with_meta(operator.begin(scene), role="demo", scene=dataclasses.asdict(scene), **meta)
    observation = operator.observe()
    with store.writer(info) as writer:  # leaving the block without commit() drops the tmp folder
        for keyframe in operator.demonstrate():
            writer.add_step(_step(observation, keyframe.action))
            observation = keyframe.observation
            operator.status(f"keyframe {writer.num_steps} recorded")
        if writer.num_steps == 0:
            operator.status("no keyframe recorded: nothing to save")
            return None
        writer.add_step(_step(observation, None))
        if not operator.succeeded():
            operator.status("the task did not succeed: demo dropped")
            return None
        return writer.commit()


# ---- 2. perturbations ---------------------------------------------------------------------------

def choose_slots(crucial: list[CrucialKeyframe], count: int, rng: np.random.Generator) -> list[CrucialKeyframe]:
    """`count` crucial keyframes, spread evenly: every one once (in random order) before any twice."""
    if not crucial:
        return []
    slots: list[CrucialKeyframe] = []
    while len(slots) < count:
        slots += [crucial[i] for i in rng.permutation(len(crucial))]
    return slots[:count]


def record_perturbation(operator: Operator, store: EpisodeStore, demo: Episode, perturbation: Perturbation,
                        **meta) -> str | None:
    """One rollout: demo prefix -> mistake -> recovery -> rest of the demo. Its episode id when the
    task succeeded, None when it did not or the arm refused a pose (nothing is kept then)."""
    try:
        return _rollout(operator, store, demo, perturbation, meta)
    except MOTION_REFUSALS as e:
        operator.status(f"the arm refused a pose of this rollout ({e}): dropped")
    except EpisodeAborted as e:
        operator.status(f"rollout {e}")
    return None


def _rollout(operator: Operator, store: EpisodeStore, demo: Episode, perturbation: Perturbation,
             meta: dict) -> str | None:
    keyframes = demo.keyframes()
    c = perturbation.keyframe_index
    operator.status(f"rollout of {demo.episode_id}: {perturbation.kind.value} mistake at keyframe {c}; "
                    "lay out the demo's scene again")
    # The demo's own scene request: its seed and, when the demo asked for one, its variation (the
    # twin draws it from the seed otherwise).
    info = operator.begin(SceneSpec(**demo.info.meta[META_KEY]["scene"]))
    info = _with_meta(dataclasses.replace(info, parent_id=demo.episode_id), role="perturbation",
                      kind=perturbation.kind.value, keyframe_index=c, mode=perturbation.mode,
                      position_offset_m=round(perturbation.position_offset_m, 5),
                      rotation_offset_deg=round(perturbation.rotation_offset_deg, 3), **meta)
    with store.writer(info) as writer:  # any exception drops the tmp folder
        observation = operator.observe()
        for waypoint in keyframes[1:c]:
            writer.add_step(_step(observation, waypoint))
            observation = operator.replay(waypoint)
        mistake = operator.guide(perturbation.mistake, TransitionType.PERTURBATION.value)
        writer.add_step(_step(observation, mistake.action, TransitionType.PERTURBATION,
                              crucial=perturbation.kind.value, mode=perturbation.mode))
        observation = mistake.observation
        reason = failure_reason(mistake.action, perturbation.expert) or ""
        for i, target in enumerate(perturbation.recovery):
            kind = TransitionType.RECOVERY if i == len(perturbation.recovery) - 1 else TransitionType.INTERMEDIATE
            reached = operator.guide(target, kind.value)
            writer.add_step(_step(observation, reached.action, kind, reason if i == 0 else ""))
            observation = reached.observation
        for waypoint in keyframes[c + 1:]:
            writer.add_step(_step(observation, waypoint))
            observation = operator.replay(waypoint)
        writer.add_step(_step(observation, None))
        if not operator.succeeded():
            operator.status("the recovery did not complete the task: rollout dropped")
            return None
        return writer.commit()


def _perturbable(config: PerturbationConfig, crucial: CrucialKeyframe, keyframes) -> bool:
    """Whether any mistake exists here: e.g. a place whose alignment point sits on it leaves every
    interpolated mistake within 1 cm / 5 deg of the expert, and such a keyframe gets no slot."""
    probe = PerturbationSampler(dataclasses.replace(config, max_attempts=200), np.random.default_rng(crucial.index))
    try:
        probe.sample(crucial, keyframes)
    except ConfigError:
        logger.info("keyframe %d (%s) leaves no room for a mistake; not perturbed", crucial.index, crucial.kind.value)
        return False
    return True


def record_perturbations(operator: Operator, store: EpisodeStore, demo: Episode, config: RecorderConfig, *,
                         seed: int, demo_index: int, done_slots: set[int] = frozenset()) -> dict:
    """Every slot of `demo` not in `done_slots`; counts of what was kept and tried."""
    task_config = config.perturbation.for_task(demo.task)
    keyframes = demo.keyframes()
    crucial = PerturbationSampler(task_config, rng_for(seed, demo.task, demo_index)).crucial_keyframes(keyframes)
    crucial = [c for c in crucial if _perturbable(task_config, c, keyframes)]
    slots = choose_slots(crucial, config.perturbations, rng_for(seed, demo.task, demo_index))
    if config.perturbations and not slots:
        logger.warning("%s: no crucial keyframe to perturb in this demo", demo.episode_id)
    kept, tried, ids = 0, 0, []
    for slot, crucial_keyframe in enumerate(slots):
        if slot in done_slots:
            continue
        for attempt in range(config.attempts_per_perturbation):
            sampler = PerturbationSampler(task_config, rng_for(seed, demo.task, demo_index, slot, attempt))
            try:
                perturbation = sampler.sample(crucial_keyframe, keyframes)
            except ConfigError as e:  # the bounds leave no room for a mistake here
                logger.warning("%s slot %d: %s", demo.episode_id, slot, e)
                break
            tried += 1
            episode_id = record_perturbation(operator, store, demo, perturbation, demo_index=demo_index,
                                             slot=slot, attempt=attempt)
            if episode_id is not None:
                kept += 1
                ids.append(episode_id)
                break
        else:
            logger.warning("%s slot %d (%s): no recovery succeeded in %d attempts", demo.episode_id, slot,
                           crucial_keyframe.kind.value, config.attempts_per_perturbation)
    return {"kept": kept, "tried": tried, "slots": len(slots), "episode_ids": ids}


# ---- resuming -----------------------------------------------------------------------------------

@dataclasses.dataclass(kw_only=True)
class DemoRecord:
    episode_id: str
    demo_index: int
    slots: set[int] = dataclasses.field(default_factory=set)  # perturbation slots already kept


def recorded(store: EpisodeStore) -> dict[str, dict[int, DemoRecord]]:
    """What the recorder already wrote into `store`: task -> demo index -> demo and its kept slots.
    Episodes from other tools (augment) carry no recorder meta and are ignored."""
    demos: dict[str, dict[int, DemoRecord]] = {}
    by_id: dict[str, DemoRecord] = {}
    children: list[tuple[str, int]] = []
    for episode_id in store.episode_ids():
        episode = store.load_document(episode_id)["episode"]
        meta = episode.get("meta", {}).get(META_KEY)
        if not isinstance(meta, Mapping):
            continue
        if meta.get("role") == "demo":
            record = DemoRecord(episode_id=episode_id, demo_index=int(meta["demo_index"]))
            demos.setdefault(episode["task"], {})[record.demo_index] = record
            by_id[episode_id] = record
        elif meta.get("role") == "perturbation":
            children.append((episode.get("parent_id"), int(meta["slot"])))
    for parent_id, slot in children:
        if parent_id in by_id:
            by_id[parent_id].slots.add(slot)
    return demos


def task_counts(store: EpisodeStore, task: str) -> dict:
    """Demos of `task` in the store and the perturbation rollouts kept for them."""
    demos = recorded(store).get(task, {})
    return {"demos": len(demos), "perturbation_episodes": sum(len(d.slots) for d in demos.values())}
