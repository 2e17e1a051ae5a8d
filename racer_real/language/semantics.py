"""What an instruction asks for, read back from its text: directions, gripper action, objects.

Used to score generated instructions against annotated ones (same reading on both sides).
"""

from __future__ import annotations

import dataclasses
import re

from racer_real.language.heuristic import DIRECTION_NAMES

# Words that name each direction of the heuristic table (the table's own name comes first).
_DIRECTION_WORDS: dict[str, tuple[str, ...]] = {
    "backward": ("backward", "backwards"),
    "forward": ("forward", "forwards"),
    "right": ("right", "rightward", "rightwards"),
    "left": ("left", "leftward", "leftwards"),
    "up": ("up", "upward", "upwards", "raise", "lift"),
    "down": ("down", "downward", "downwards", "descend"),
}
assert set(_DIRECTION_WORDS) == set(DIRECTION_NAMES)
# Every gripper phrasing of the template annotator (annotation/template.py OPEN / CLOSE) must match here.
_OPEN_RE = re.compile(r"\b(open(?:s|ing)? (?:the |its )?(?:gripper|fingers)|release|let go|drop)\b", re.IGNORECASE)
_CLOSE_RE = re.compile(r"\b(close(?:s|ing)? (?:the |its )?(?:gripper|fingers)|grasp|grip|grab|pick (?:it )?up|pinch)\b",
                       re.IGNORECASE)


@dataclasses.dataclass(frozen=True, kw_only=True)
class InstructionSemantics:
    directions: frozenset[str]
    gripper: str | None  # "open", "close" or None when the text names no gripper action
    objects: frozenset[str]


def read_instruction(text: str, object_names: tuple[str, ...] | list[str] = ()) -> InstructionSemantics:
    words = set(re.findall(r"[a-z]+", text.lower()))
    directions = frozenset(d for d, synonyms in _DIRECTION_WORDS.items() if words & set(synonyms))
    opens, closes = bool(_OPEN_RE.search(text)), bool(_CLOSE_RE.search(text))
    gripper = "open" if opens and not closes else "close" if closes and not opens else None
    lowered = " " + " ".join(re.findall(r"[a-z0-9]+", text.lower())) + " "
    objects = frozenset(name for name in object_names
                        if f" {' '.join(re.findall(r'[a-z0-9]+', name.lower()))} " in lowered)
    return InstructionSemantics(directions=directions, gripper=gripper, objects=objects)


def instructions_agree(generated: str, annotated: str, object_names: tuple[str, ...] | list[str] = ()) -> bool:
    """Same directions, same gripper action and the right objects (the supervisor's accuracy measure).

    Objects agree when the generated text names only objects the annotation names, and at least one
    of them when the annotation names any. Not set equality: rich annotations mention extra objects
    at random for variety ("the lemon next to the bowl", "The gripper holds the apple. ..."), which
    no model can guess; naming a wrong object or none at all still disagrees."""
    return all(agreement_parts(generated, annotated, object_names).values())


def agreement_parts(generated: str, annotated: str, object_names: tuple[str, ...] | list[str] = ()) -> dict[str, bool]:
    """`instructions_agree` part by part: {"directions", "gripper", "objects"} -> agree."""
    a = read_instruction(generated, object_names)
    b = read_instruction(annotated, object_names)
    return {"directions": a.directions == b.directions, "gripper": a.gripper == b.gripper,
            "objects": a.objects <= b.objects and (bool(a.objects) or not b.objects)}
