"""The supervisor's prompt and reply, as RACER writes them.

Prompt (DESIGN.md, byte for byte):

    <image>\\nThe task goal is: {goal}. In the previous step, the robot arm was given the
    following instruction: "{prev}". {robot_state_description} Based on the visual observation
    and the context, how does the robot fulfil that previous instruction and what's the next
    instruction for the robot arm?

with the public code's variant for the first step, where there is no previous instruction.
Reply: an analysis of the last step, then `The next instruction is: {instruction}`. The
analysis opens with one of three fixed sentences so that the assessment can be read back
without guessing; free-form replies (an LLM's, a half-trained model's) are still parsed.
"""

from __future__ import annotations

import dataclasses
import enum
import re

IMAGE_TOKEN = "<image>"
PROMPT_TEMPLATE = (
    IMAGE_TOKEN + "\nThe task goal is: {goal}. In the previous step, the robot arm was given the following "
    "instruction: \"{prev}\". {robot_state_description} Based on the visual observation and the context, "
    "how does the robot fulfil that previous instruction and what's the next instruction for the robot arm?")
FIRST_STEP_TEMPLATE = (
    IMAGE_TOKEN + "\nThe task goal is: {goal}. This is the first step and the robot is about to start the task. "
    "Based on the visual observation and the context, how does the robot fulfil that previous instruction "
    "and what's the next instruction for the robot arm?")

NEXT_MARKER = "The next instruction is:"
SUCCESS_OPENING = "The robot followed the previous instruction."
FAILURE_OPENING = "The robot failed to follow the previous instruction."
CATASTROPHIC_OPENING = "The robot failed and the scene is beyond recovery."
FIRST_STEP_OPENING = "This is the first step."
HELP_INSTRUCTION = "Stop and ask a human for help."


class Assessment(str, enum.Enum):
    SUCCESS = "success"
    FAILURE = "failure"
    UNKNOWN = "unknown"  # first step, or a reply that says neither


@dataclasses.dataclass(frozen=True, kw_only=True)
class SupervisorOutput:
    """A parsed supervisor reply."""

    assessment: Assessment
    analysis: str  # everything before the next instruction
    next_instruction: str  # "" when the reply holds none
    ask_for_help: bool  # the supervisor judged the scene beyond recovery
    well_formed: bool  # the reply had exactly the expected shape
    raw: str = ""


def build_prompt(goal: str, prev_instruction: str | None, robot_state_description: str = "") -> str:
    """The supervisor prompt; `prev_instruction` None selects the first-step variant.

    A trailing period on the goal is dropped so the template's own period does not double it;
    double quotes inside the previous instruction become single quotes so it stays one quoted span.
    """
    goal = _clean(goal).rstrip(".")
    if not goal:
        raise ValueError("the task goal is empty: pass the episode's goal text, e.g. 'put the apple in the bowl'")
    if prev_instruction is None:
        return FIRST_STEP_TEMPLATE.format(goal=goal)
    return PROMPT_TEMPLATE.format(goal=goal, prev=_clean(prev_instruction).replace('"', "'"),
                                  robot_state_description=_clean(robot_state_description))


def compose_reply(assessment: Assessment, next_instruction: str, analysis: str = "", *,
                  first_step: bool = False, ask_for_help: bool = False) -> str:
    """The training target: fixed opening, optional analysis, then the next instruction."""
    if first_step:
        opening = FIRST_STEP_OPENING
    elif ask_for_help:
        opening = CATASTROPHIC_OPENING
        next_instruction = HELP_INSTRUCTION
    elif assessment is Assessment.FAILURE:
        opening = FAILURE_OPENING
    elif assessment is Assessment.SUCCESS:
        opening = SUCCESS_OPENING
    else:
        raise ValueError("compose_reply needs a success or failure assessment except on the first step")
    head = " ".join(p for p in (opening, _clean(analysis)) if p)
    return f"{head} {NEXT_MARKER} {_clean(next_instruction)}"


_MARKER_RE = re.compile(r"the\s+next\s+instruction\s+(?:is|would\s+be|should\s+be)\s*[:\-]?\s*", re.IGNORECASE)
_HELP_RE = re.compile(r"\b(ask|call|get|request)\b[^.]*\b(human|operator|person|help)\b|\bbeyond recovery\b",
                      re.IGNORECASE)
_FAILURE_RE = re.compile(r"\b(fail(?:ed|s|ure)?|did not|didn't|missed|wrong|incorrect(?:ly)?|mistake|"
                         r"dropped|knocked)\b", re.IGNORECASE)
_SUCCESS_RE = re.compile(r"\b(followed|success(?:fully)?|succeeded|fulfilled|completed|correctly)\b", re.IGNORECASE)


def parse_reply(text: str) -> SupervisorOutput:
    """Read a reply back into a SupervisorOutput; never raises on odd text.

    The first `The next instruction is:` splits analysis from instruction; the instruction runs
    to the first line break or a repeated marker (models that do not stop repeat themselves).
    Without the marker, the last sentence stands in for the instruction.
    """
    raw = text
    text = text.replace("\r", "")
    match = _MARKER_RE.search(text)
    if match:
        analysis = _clean(text[:match.start()])
        rest = text[match.end():]
        again = _MARKER_RE.search(rest)
        if again:
            rest = rest[:again.start()]
        instruction = _clean(rest.split("\n")[0] if rest.strip() else "").strip("\"'")
    else:
        sentences = [s for s in re.split(r"(?<=[.!?])\s+", _clean(text)) if s]
        instruction = sentences[-1] if sentences else ""
        analysis = " ".join(sentences[:-1])
    ask_for_help = bool(_HELP_RE.search(instruction) or _HELP_RE.search(analysis))
    assessment = _assess(analysis, ask_for_help)
    well_formed = bool(match) and bool(instruction) and analysis.startswith(
        (SUCCESS_OPENING, FAILURE_OPENING, CATASTROPHIC_OPENING, FIRST_STEP_OPENING))
    return SupervisorOutput(assessment=assessment, analysis=analysis, next_instruction=instruction,
                            ask_for_help=ask_for_help, well_formed=well_formed, raw=raw)


def _assess(analysis: str, ask_for_help: bool) -> Assessment:
    if analysis.startswith((FAILURE_OPENING, CATASTROPHIC_OPENING)) or ask_for_help:
        return Assessment.FAILURE
    if analysis.startswith(SUCCESS_OPENING):
        return Assessment.SUCCESS
    if analysis.startswith(FIRST_STEP_OPENING):
        return Assessment.UNKNOWN
    failed, succeeded = bool(_FAILURE_RE.search(analysis)), bool(_SUCCESS_RE.search(analysis))
    if failed and not succeeded:
        return Assessment.FAILURE
    if succeeded and not failed:
        return Assessment.SUCCESS
    return Assessment.UNKNOWN


def _clean(text: str) -> str:
    """Collapse whitespace runs so that templates never carry doubled spaces or line breaks."""
    return " ".join(str(text).split())
