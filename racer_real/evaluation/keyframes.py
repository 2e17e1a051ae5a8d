"""`python -m racer_real.evaluation.keyframes CHECKPOINT STORE`: the actor's open-loop error at every keyframe.

    python -m racer_real.evaluation.keyframes runs/actor data/unseen_demos --json out/keyframes.json

Closed-loop success hides where an actor goes wrong: an episode stops at the first keyframe it
cannot reach, and a held-out average over all steps is dominated by the easy ones (the descents,
grasps and lifts, which start right above or at their target). This asks the checkpoint for every
expert step of a store the way `augment --mistakes-from` does (the step's recorded observation,
the instruction kind its recipe trained on) and tables the error per task and keyframe, so a
keyframe missed on every scene stands out. Record the store with another `--seed` than the
training demos to measure unseen scenes; run it on the training store to tell underfitting
(missed there too) from overfitting.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
from pathlib import Path

import numpy as np

from racer_real.cli import add_common_args, progress_bar, run_command
from racer_real.dataset import EpisodeStore
from racer_real.dataset.schema import TransitionType, grasp_angle_deg
from racer_real.errors import DatasetError

NEAR_M = 0.02  # the evaluation's reach tolerance (`evaluate --reach-tolerance`)


@dataclasses.dataclass(frozen=True)
class KeyframeError:
    task: str
    episode_id: str
    keyframe: int  # 1: the first keyframe after the episode's start
    translation_m: float
    rotation_deg: float  # up to the gripper's half turn: the same grasp
    gripper_right: bool


def keyframe_errors(checkpoint_dir: str | Path, store: EpisodeStore, tasks: list[str] | None = None,
                    episodes_per_task: int | None = None, progress: bool = True) -> list[KeyframeError]:
    """The checkpoint's answer at every expert step of (the first `episodes_per_task` episodes per task of) `store`."""
    from racer_real.augmentation.policy import check_instructions, load_predictor

    chosen, per_task = [], collections.Counter()
    for episode_id in store.episode_ids():
        episode = store.load(episode_id)
        if tasks and episode.task not in tasks:
            continue
        if episodes_per_task is not None and per_task[episode.task] >= episodes_per_task:
            continue
        per_task[episode.task] += 1
        chosen.append(episode)
    if not chosen:
        raise DatasetError(f"{store.root} holds no episode of {tasks or 'any task'}: record demos into it first")
    check_instructions(chosen[0], checkpoint_dir)
    predict = load_predictor(checkpoint_dir)
    errors = []
    for episode in progress_bar(chosen, desc="keyframes", unit="ep", disable=not progress):
        for index, step in enumerate(episode.steps[:-1]):
            if step.transition_type is not TransitionType.EXPERT or step.action is None:
                continue
            answer, label = predict(episode, index + 1), step.action
            errors.append(KeyframeError(
                task=episode.task, episode_id=episode.episode_id, keyframe=index + 1,
                translation_m=float(np.linalg.norm(answer.position - label.position)),
                rotation_deg=grasp_angle_deg(answer.quat_xyzw, label.quat_xyzw),
                gripper_right=answer.gripper_open == label.gripper_open))
    return errors


def summarize(errors: list[KeyframeError]) -> list[dict]:
    """One row per (task, keyframe): count, median errors, the share within the reach tolerance."""
    groups = collections.defaultdict(list)
    for e in errors:
        groups[(e.task, e.keyframe)].append(e)
    rows = []
    for (task, keyframe), group in sorted(groups.items()):
        t = np.array([e.translation_m for e in group])
        rows.append({"task": task, "keyframe": keyframe, "n": len(group),
                     "median_translation_m": round(float(np.median(t)), 4),
                     "max_translation_m": round(float(t.max()), 4),
                     "within_2cm": round(float(np.mean(t <= NEAR_M)), 3),
                     "median_rotation_deg": round(float(np.median([e.rotation_deg for e in group])), 2),
                     "gripper_accuracy": round(float(np.mean([e.gripper_right for e in group])), 3)})
    return rows


def format_table(rows: list[dict]) -> str:
    lines = ["| task | keyframe | steps | median error | worst | within 2 cm | median rotation | gripper right |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['task']} | {r['keyframe']} | {r['n']} | {r['median_translation_m'] * 100:.1f} cm "
                     f"| {r['max_translation_m'] * 100:.1f} cm | {r['within_2cm']:.0%} "
                     f"| {r['median_rotation_deg']:.1f}° | {r['gripper_accuracy']:.0%} |")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.evaluation.keyframes", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="a servable checkpoint folder (backend.yaml), as `serve --checkpoint`")
    parser.add_argument("store",
                        help="an episode store with expert demos (annotated when the actor reads instructions)")
    parser.add_argument("--task", action="append", dest="tasks", metavar="TASK", help="only this task (repeatable)")
    parser.add_argument("--episodes", type=int, default=None, help="at most this many episodes per task (default all)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_common_args(parser, station=False)
    return parser


def _body(args) -> dict:
    if args.episodes is not None and args.episodes < 1:
        raise DatasetError(f"--episodes must be at least 1, got {args.episodes}")
    errors = keyframe_errors(args.checkpoint, EpisodeStore(args.store), args.tasks, args.episodes,
                             progress=not args.no_progress)
    rows = summarize(errors)
    print(format_table(rows))
    return {"checkpoint": args.checkpoint, "store": args.store, "keyframes": rows,
            "steps": [dataclasses.asdict(e) for e in errors]}


def main(argv=None) -> int:
    return run_command("evaluation.keyframes", _body, _parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
