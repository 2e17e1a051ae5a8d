"""Real episodes cannot be rolled out: `augment` checks them and fills their failure reasons.

A real episode recorded with the guided protocol already holds its perturbation, intermediate
and recovery steps. Checked here: the schema (`validate_episode`), the order of the labels
(a perturbation leads into a failure state whose step recovers, an intermediate is followed by
a recovery, a catastrophic step is the last), and the operator's scene file (the objects the
annotator may name; docs/augment_annotate.md). Labelled: the failure reason of every failure
state, from the reached pose against the expert pose the recovery goes back to.
"""

from __future__ import annotations

from racer_real.contracts import Waypoint
from racer_real.annotation.scene_file import SCENE_FILE, load_scene_objects
from racer_real.dataset import Episode, EpisodeStore, TransitionType, validate_episode
from racer_real.errors import DatasetError
from racer_real.language.heuristic import failure_reason

META_KEY = "augment_check"

_AFTER_PERTURBATION = (TransitionType.RECOVERY, TransitionType.INTERMEDIATE, TransitionType.CATASTROPHIC)


def label_problems(episode: Episode) -> list[str]:
    problems = []
    steps = episode.steps
    for i, step in enumerate(steps):
        t = step.transition_type
        nxt = steps[i + 1].transition_type if i + 1 < len(steps) else None
        if t is TransitionType.PERTURBATION and nxt not in _AFTER_PERTURBATION:
            problems.append(f"step {i} is a perturbation but step {i + 1} is {nxt and nxt.value}: the failure state "
                            "after a mistake must be labelled recovery, intermediate or catastrophic")
        if t is TransitionType.INTERMEDIATE and nxt is not TransitionType.RECOVERY:
            problems.append(f"step {i} is an intermediate but step {i + 1} is {nxt and nxt.value}, not a recovery")
        if t is TransitionType.CATASTROPHIC and i != len(steps) - 1:
            problems.append(f"step {i} is catastrophic but is not the last step: nothing follows a catastrophe")
    return problems


def failure_reasons(episode: Episode) -> dict[int, str]:
    """Failure states (the step after a perturbation) without a reason -> the heuristic reason."""
    reasons = {}
    steps = episode.steps
    for i in range(1, len(steps)):
        if steps[i - 1].transition_type is not TransitionType.PERTURBATION or steps[i].failure_reason:
            continue
        expert = next((s.action for s in steps[i:] if s.transition_type is TransitionType.RECOVERY), None)
        if expert is not None:
            reached = Waypoint.from_pose(steps[i].X_BaseEE, steps[i].gripper_open, ignore_collision=False)
            reasons[i] = failure_reason(reached, expert) or ""
    return {i: r for i, r in reasons.items() if r}


def check_and_label(store: EpisodeStore, episode_id: str) -> dict:
    """Check one real episode and write its failure reasons; returns what was found."""
    problems = validate_episode(store, episode_id, check_images=False)
    if problems:
        return {"episode": episode_id, "ok": False, "problems": problems, "labelled": 0}
    episode = store.load(episode_id)
    problems = label_problems(episode)
    scene_path = store.root / episode_id / SCENE_FILE
    scene_objects = 0
    try:
        scene_objects = len(load_scene_objects(scene_path)) if scene_path.is_file() else 0
    except DatasetError as e:
        problems.append(str(e))
    if not scene_path.is_file() and not episode.info.scene_objects:
        problems.append(f"no scene file {scene_path}: write the objects on the table there (name, colour, shape, "
                        "position) so annotation can name them; see docs/augment_annotate.md")
    reasons = failure_reasons(episode)
    summary = {"ok": not problems, "problems": problems, "labelled": len(reasons), "scene_objects": scene_objects}
    store.update_annotations(episode_id, {}, failure_reasons=reasons, episode_meta={META_KEY: summary})
    return {"episode": episode_id, **summary}
