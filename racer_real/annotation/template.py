"""The offline annotator: `simple`, `rich` and `rich_no_failure_analysis` from templates.

Rich instructions are built from four parts, as in the paper: a failure analysis (failure
states only), the fine-grained spatial movement (the heuristic change, in words), the target
object with its attributes (colour, shape, where it is) and the expected outcome. Each part has
several phrasings and the sentence order varies, drawn from a generator seeded per (seed,
episode, step), so a rerun writes the same text and a model cannot key on one template.

Direction and gripper words appear only where the heuristic change has them (no "pick up"
for a sideways move, no "left" in an object's location): `rich_no_failure_analysis` and
`simple` read back through `racer_real.language.semantics` to exactly the heuristic's directions.
"""

from __future__ import annotations

import zlib

import numpy as np

from racer_real.annotation.context import StepContext, heuristic_text
from racer_real.dataset import Instructions, SceneObject
from racer_real.language.heuristic import A_LITTLE, SIGNIFICANTLY
from racer_real.language.prompt import HELP_INSTRUCTION

MAGNITUDE = {A_LITTLE: ("a little", "slightly", "a bit", "a touch"),
             SIGNIFICANTLY: ("significantly", "a lot", "considerably", "well")}
MOVE_VERBS = ("move", "shift", "bring the gripper", "take the gripper", "guide the arm")
ROTATE_VERBS = ("rotate the gripper", "turn the gripper", "twist the wrist")
CLOSE = ("close the gripper", "close the fingers", "grip")
OPEN = ("open the gripper", "release", "open the fingers")
SHAPE_WORDS = {"sphere": "round", "ellipsoid": "oval", "capsule": "elongated", "box": "boxy", "cylinder": "cylindrical",
               "cube": "cubic", "button": "round", "container": "", "drawer handle": "", "shelf level": "",
               "cabinet": "", "shelf": ""}
PURPOSE = {  # phase -> phrasings of what the step is for ({t}: target, {h}: held object)
    "align": ("to align with {t}", "to get into position at {t}", "to hover in line with {t}"),
    "approach": ("to reach {t}", "to get the fingers around {t}", "to close in on {t}"),
    "grasp": ("to grasp {t}", "to take hold of {t}", "to grab {t}"),
    "lift": ("to raise {h}", "to lift {h} clear of the table", "to raise {h} off the table"),
    "carry": ("to carry {h} to {t}", "to bring {h} over to {t}", "to take {h} across to {t}"),
    "release": ("to leave {h} in {t}", "to set {h} into {t}", "to let {h} rest in {t}"),
    "retreat": ("to back away from {t}", "to clear the area around {t}", "to get the hand away from {t}"),
    "press": ("to press {t}", "to push {t} in", "to press on {t}"),
    "back_off": ("to come back off {t}", "to let {t} spring back", "to ease off {t}"),
    "pull": ("to pull {t} open", "to slide {t} out", "to draw {t} out"),
    "rotate": ("to match the orientation of {t}", "to turn in line with {t}", "to square the gripper to {t}"),
    "reposition": ("to get back into a good position for {t}", "to prepare another attempt at {t}",
                   "to return to the approach path of {t}"),
}
OUTCOME = {
    "align": ("The gripper should then be aligned with {n}.", "After this the gripper is ready to go for {n}."),
    "approach": ("The fingers should then sit around {n}.", "That brings the fingers to {n}."),
    "grasp": ("Then {n} is held firmly.", "After that {n} should be secure in the hand."),
    "lift": ("Then {n} is clear of the table.", "That keeps {n} safely in the hand and off the table."),
    "carry": ("Then {n} is over its destination.", "That brings {n} into position for placing."),
    "release": ("Then {n} rests where it belongs.", "After that {n} is in place."),
    "retreat": ("Then the hand is clear of the scene.", "That leaves the gripper free for the next move."),
    "press": ("The button should then click in.", "That registers the press."),
    "back_off": ("Then the button is free again.", "That lets the button spring back."),
    "pull": ("Then the drawer slides out.", "That opens the drawer far enough."),
    "rotate": ("Then the gripper is oriented correctly.", "That fixes the orientation."),
    "reposition": ("From there the robot can try again.", "That gives the robot room for a clean retry."),
}
OPENER = {  # status of the previous phase, said before the next instruction (no direction words)
    "align": ("The gripper is aligned with {n}.", "Good, the gripper is in position at {n}."),
    "approach": ("The fingers are around {n}.", "The gripper has reached {n}."),
    "grasp": ("{N} is in the hand now.", "The gripper holds {n}."),
    "lift": ("{N} is off the table.", "The gripper has raised {n}."),
    "carry": ("{N} is over its destination.", "The gripper has brought {n} across."),
    "press": ("{N} has been pressed.", "The press went through."),
    "pull": ("The drawer has slid out.", "The drawer is pulled out."),
}
FAILURE_PREFIX = ("", "That went wrong: ", "The last move missed. ", "Mistake: ", "The previous action failed. ")
RECOVERY_OUTCOME = ("This gets the robot back on track.", "That undoes the mistake.",
                    "This corrects the error before going on.")
CATASTROPHE = ("The scene is beyond recovery.", "The robot cannot fix this on its own.",
               "No robot action can undo this.")


def step_rng(seed: int, episode_key: str, index: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(episode_key.encode()), index])


def _pick(rng: np.random.Generator, options: tuple[str, ...]) -> str:
    return options[int(rng.integers(len(options)))]


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def short_name(o: SceneObject | None) -> str:
    return f"the {o.name}" if o is not None else "the target"


def described(o: SceneObject | None, others: tuple[SceneObject, ...], rng: np.random.Generator) -> str:
    """'the round red apple next to the lemon': colour, shape and location, in varying amounts."""
    if o is None:
        return "the target"
    words = []
    shape = SHAPE_WORDS.get(o.shape, "")
    if shape and rng.random() < 0.3:
        words.append(shape)
    if o.colour and o.colour not in o.name and rng.random() < 0.8:
        words.append(o.colour)
    text = " ".join(["the", *words, o.name])
    if rng.random() < 0.3:
        text += " " + _location(o, others, rng)
    return text


def _location(o: SceneObject, others: tuple[SceneObject, ...], rng: np.random.Generator) -> str:
    p = np.asarray(o.position, dtype=float)
    rest = [x for x in others if x.name != o.name]
    if rest and rng.random() < 0.6:
        near = min(rest, key=lambda x: float(np.linalg.norm(np.asarray(x.position)[:2] - p[:2])))
        return f"{_pick(rng, ('next to', 'beside', 'near'))} the {near.name}"
    if p[0] < 0.45:
        return _pick(rng, ("near the robot base", "closest to the robot"))
    if p[0] > 0.6:
        return _pick(rng, ("far from the robot", "at the far end of the table", "nearest the camera"))
    return _pick(rng, ("in the middle of the table", "at the centre of the workspace"))


def movement_phrase(ctx: StepContext, rng: np.random.Generator) -> str:
    change = ctx.change
    verb = _pick(rng, MOVE_VERBS)
    parts = []
    if change.movements:
        moves = [f"{m.direction} {_pick(rng, MAGNITUDE[m.magnitude])}" for m in change.movements]
        parts.append(f"{verb} " + (" and ".join(moves) if len(moves) < 3 else ", ".join(moves[:-1]) + " and " + moves[-1]))
    if change.rotated:
        r = change.rotation
        axis = f" about its {r.axis}-axis" if r.axis else ""
        parts.append(f"{_pick(rng, ROTATE_VERBS)} {_pick(rng, MAGNITUDE[r.magnitude])}{axis}")
    if change.gripper_changed:
        parts.append(_pick(rng, OPEN if change.gripper_after_open else CLOSE))
    if not parts:
        parts.append("hold the gripper where it is")
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def simple_instruction(ctx: StepContext) -> str:
    if ctx.status == "catastrophic":
        return "ask for help"
    if ctx.status == "done":
        return "stop"
    change = ctx.change
    name = ctx.target.name if ctx.target else "target"
    main = max(change.movements, key=lambda m: m.distance_m).direction if change.movements else None
    if ctx.status in ("failure", "recovering") or ctx.phase in ("approach", "retreat", "back_off"):
        if change.gripper_changed and main is None:
            return "open the gripper" if change.gripper_after_open else "close the gripper"
        if main is None:
            return "rotate the gripper"
        extra = (" and open the gripper" if change.gripper_after_open else " and close the gripper") \
            if change.gripper_changed else ""
        return f"move {main}{extra}"
    held = ctx.held.name if ctx.held else name
    verbs = {"grasp": f"grasp the {name}", "release": f"release the {held}", "press": f"press the {name}",
             "pull": f"pull the {held}", "lift": f"lift the {held}", "carry": f"move to the {name}",
             "align": f"move to the {name}", "rotate": "rotate the gripper", "reposition": f"back off from the {name}"}
    text = verbs[ctx.phase]
    if ctx.phase == "pull" and change.gripper_changed:
        text += " and release it"
    return text


def rich_instructions(ctx: StepContext, objects: tuple[SceneObject, ...], rng: np.random.Generator,
                      prev: StepContext | None) -> tuple[str, str]:
    """(rich, rich_no_failure_analysis) for one step."""
    if ctx.status == "catastrophic":
        tail = f"{_pick(rng, CATASTROPHE)} {HELP_INSTRUCTION}"
        reason = ctx.failure_reason or "Something went badly wrong."
        return f"{reason} {tail}", tail
    if ctx.status == "done":
        text = _pick(rng, ("The task is complete, nothing remains to be done.", "The goal is achieved, so stop here.",
                           "Everything is done; the robot can stop."))
        return text, text
    target = described(ctx.target, objects, rng)
    held = short_name(ctx.held)
    purpose = _pick(rng, PURPOSE[ctx.phase]).format(t=target, h=held)
    movement = movement_phrase(ctx, rng)
    form = int(rng.integers(3))
    if form == 0:
        main = f"{_cap(movement)} {purpose}."
    elif form == 1:
        main = f"{_cap(purpose)}, {movement}."
    else:
        main = f"{_pick(rng, ('Now', 'Next', 'Then'))} {movement} {purpose}."
    name = short_name(ctx.held if ctx.phase in ("lift", "carry", "release") else ctx.target)
    outcome = _pick(rng, OUTCOME[ctx.phase]).format(n=name)
    if ctx.status in ("failure", "recovering") and rng.random() < 0.7:
        outcome = _pick(rng, RECOVERY_OUTCOME)
    sentences = [main, outcome] if rng.random() < 0.5 or ctx.status == "failure" else [main]
    if ctx.status == "expert" and prev is not None and prev.phase in OPENER and rng.random() < 0.25:
        n = short_name(prev.held if prev.phase in ("grasp", "lift", "carry") and prev.held else prev.target)
        sentences.insert(0, _pick(rng, OPENER[prev.phase]).format(n=n, N=_cap(n)))
    no_failure = " ".join(sentences)
    if ctx.status != "failure" or not ctx.failure_reason:
        return no_failure, no_failure
    prefix = _pick(rng, FAILURE_PREFIX)
    reason = ctx.failure_reason if not prefix.endswith(": ") else ctx.failure_reason[:1].lower() + ctx.failure_reason[1:]
    return f"{prefix}{reason} {no_failure}", no_failure


def annotate_template(contexts: list[StepContext], objects: tuple[SceneObject, ...], *, seed: int,
                      episode_key: str) -> list[Instructions]:
    out = []
    for ctx in contexts:
        rich, rich_nfa = _rich_of(contexts, ctx, objects, step_rng(seed, episode_key, ctx.index))
        out.append(Instructions(heuristic=heuristic_text(ctx.change, ctx.status), simple=simple_instruction(ctx),
                                rich=rich, rich_no_failure_analysis=rich_nfa))
    return out


#: Seeds of `rewordings`, far from annotate's --seed so that they are other draws than the stored labels.
REWORDING_SEED = 1_000_000


def rewordings(contexts: list[StepContext], objects: tuple[SceneObject, ...], *, episode_key: str, count: int,
               field: str = "rich") -> list[tuple[str, ...]]:
    """Per step, `count` other wordings of its `field` ("rich" or "rich_no_failure_analysis"): the
    same move, target and failure analysis in phrasings drawn with other seeds than annotate's."""
    column = {"rich": 0, "rich_no_failure_analysis": 1}[field]
    return [tuple(_rich_of(contexts, ctx, objects, step_rng(REWORDING_SEED + k, episode_key, ctx.index))[column]
                  for k in range(count)) for ctx in contexts]


def _rich_of(contexts: list[StepContext], ctx: StepContext, objects, rng) -> tuple[str, str]:
    return rich_instructions(ctx, objects, rng, contexts[ctx.index - 1] if ctx.index > 0 else None)
