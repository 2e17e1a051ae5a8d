"""Checks that an instruction agrees with the heuristic and names only objects in the scene."""

from __future__ import annotations

import re

from racer_real.annotation.context import StepContext
from racer_real.dataset import SceneObject
from racer_real.language.heuristic import OPPOSITE
from racer_real.language.semantics import read_instruction

# Object nouns an annotator might make up; one that names nothing in the scene is a hallucination.
# ("can" is left out: it is mostly the verb; a soup can is still checked through "soup".)
KNOWN_NOUNS = frozenset({
    "apple", "lemon", "banana", "orange", "pear", "fruit", "bowl", "tray", "plate", "cup", "mug", "jar", "bottle",
    "tin", "box", "block", "cube", "drawer", "cabinet", "button", "shelf", "book", "sponge", "lid", "basket", "soup", "juice"})
ALWAYS_PRESENT = frozenset({"table", "gripper", "robot", "arm", "hand", "fingers", "camera", "scene"})


def scene_nouns(objects: tuple[SceneObject, ...]) -> set[str]:
    nouns = set(ALWAYS_PRESENT)
    for o in objects:
        nouns.update(re.findall(r"[a-z]+", o.name.lower()))
        nouns.update(re.findall(r"[a-z]+", o.shape.lower()))
    return nouns


def _singular(word: str) -> str:
    return word[:-1] if word.endswith("s") and word[:-1] in KNOWN_NOUNS else word


def missing_objects(text: str, objects: tuple[SceneObject, ...]) -> list[str]:
    present = scene_nouns(objects)
    words = {_singular(w) for w in re.findall(r"[a-z]+", text.lower())}
    return sorted(w for w in words & KNOWN_NOUNS if w not in present)


def problems(ctx: StepContext, objects: tuple[SceneObject, ...], simple: str, rich: str, rich_nfa: str) -> list[str]:
    """Why these instructions cannot label this step (empty when they can).

    Directions are checked on `simple` and `rich_no_failure_analysis` only: the failure analysis
    of `rich` names where the gripper went wrong, the opposite of where it must go."""
    found = []
    for name, text in (("simple", simple), ("rich", rich), ("rich_no_failure_analysis", rich_nfa)):
        if not text.strip():
            found.append(f"{name} is empty")
            continue
        missing = missing_objects(text, objects)
        if missing:
            found.append(f"{name} names {', '.join(missing)}, which the scene does not have")
    change = ctx.change
    if change is None:
        return found
    wanted = change.directions
    for name, text in (("simple", simple), ("rich_no_failure_analysis", rich_nfa)):
        read = read_instruction(text)
        contradicting = sorted(d for d in read.directions if OPPOSITE[d] in wanted and d not in wanted)
        if contradicting:
            found.append(f"{name} says {', '.join(contradicting)} but the gripper must move "
                         f"{', '.join(sorted(wanted))}")
        if change.gripper_changed:
            expected = "open" if change.gripper_after_open else "close"
            if read.gripper is not None and read.gripper != expected:
                found.append(f"{name} says to {read.gripper} the gripper, the action does {expected} it")
    if wanted and not read_instruction(rich_nfa).directions & wanted:
        found.append(f"rich_no_failure_analysis names none of the directions {', '.join(sorted(wanted))}")
    return found
