"""The evaluation's scripted instructor: the twin's expert, put into words (`evaluate --instructions`).

- ``oracle``: every step's instruction is the template annotator's rich instruction for the move
  from the current state to the scripted expert's next keyframe, with a failure analysis when the
  last motion missed the keyframe it was asked for: the language the actor was trained on, for
  measuring the actor alone. A keyframe reached where nothing happened (a press that did not
  click, `Task.acted`) is asked for again from the keyframe before it (above the button). An item
  to pick that a miss knocked away or dropped (`Task.loose_items`: out of the hand, and 3 cm from
  where it lay or was last held, or out of the hand while the plan has it grasped or carried and
  the hand held it once or shut on nothing) is planned for again where it lies, as a supervisor
  looking at the scene would: told to go back to the empty spot, the arm was asked for moves that
  lead nowhere. The supervisor is not asked (an operator instruction overrides it).
- ``human``: RACER+H. The supervisor speaks first; the scripted human reads its instruction and,
  when its directions, gripper action or target objects disagree with the expert's (read back by
  `racer_real.language.semantics`, the supervisor's accuracy measure), replaces it with a simple
  correct one, as the paper's humans did. The robot loop counts the interventions.

The expert plans in its own twin of the episode (`ScriptedExpertBackend`, rebuilt from the seed and
variation), so goal changes replan from the keyframes the robot reached, as with `serve` of a
scripted expert. Only the twin has an expert: there is no instructor on hardware.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from racer_real.annotation.context import step_contexts
from racer_real.annotation.template import rich_instructions, simple_instruction, step_rng
from racer_real.contracts import Observation, Waypoint
from racer_real.dataset import Episode, EpisodeInfo, Step
from racer_real.errors import ConfigError
from racer_real.language.heuristic import as_waypoint, failure_reason
from racer_real.language.semantics import instructions_agree
from racer_real.serving.expert_backend import ScriptedExpertBackend, ScriptedExpertConfig
from racer_real.serving.protocol import StepRequest

logger = logging.getLogger(__name__)

INSTRUCTION_SOURCES = ("supervisor", "oracle", "human")
DISPLACED_M = 0.03  # an item this far (horizontally) from where the plan found it has been moved
SHUT_M = 0.005  # fingers closer than this hold nothing: they closed past every item


@dataclasses.dataclass
class _ReachCounts:
    first_tries: int = 0
    first_reached: int = 0
    retries: int = 0
    retry_reached: int = 0
    replans: int = 0  # plans made again for a loose item knocked away or dropped

    def count(self, *, retry: bool, reached: bool) -> None:
        if retry:
            self.retries += 1
            self.retry_reached += int(reached)
        else:
            self.first_tries += 1
            self.first_reached += int(reached)


class ExpertInstructor:
    """One per evaluation worker; `start` it for every episode."""

    def __init__(self, mode: str, scenario_path: str | None = None, seed: int = 0,
                 reach_tolerance: tuple[float, float] = (0.02, 6.0)):
        """`reach_tolerance` (metres, degrees): how close the arm must come to an expert keyframe for
        the instructor to move on to the next one; short of it, the next instruction asks again."""
        if mode not in ("oracle", "human"):
            raise ConfigError(f"instructor mode must be 'oracle' or 'human', got {mode!r}")
        self.mode = mode
        self.seed = seed
        metres, degrees = reach_tolerance
        # The press that looks reached but did not click is asked for again: only here, beside the
        # robot's own twin, can the expert see that.
        self.expert = ScriptedExpertBackend(
            ScriptedExpertConfig(reach_tolerance_m=metres, reach_tolerance_deg=degrees), scenario_path,
            acted=lambda keyframe: self._station.task.acted(self._station, keyframe))
        self._station = None
        self._sim_episode = None
        self._wording_key = ""
        self._scene_objects: tuple = ()  # where the objects were when the episode (or its last plan) began
        self._expected_at: dict[str, np.ndarray] = {}  # loose item -> xy where it lay or was last held
        self._was_held: set[str] = set()  # loose items the hand has held under the current plan
        self._history: list[Step] = []  # executed steps of this episode (state + the waypoint executed)
        self._asked: Waypoint | None = None  # the expert keyframe the last instruction described
        self._asked_from: Waypoint | None = None  # ... and where the arm was then
        self._moved = False  # a motion ran since the last instruction (a held step is asked again as is)
        self._asked_again = False  # the last instruction asked again for a keyframe the arm had missed
        self._reach = _ReachCounts()

    def start(self, environment, wording_key: str | None = None) -> None:
        """A new episode in `environment` (a `SimEnvironment`). `wording_key` seeds the phrasing of
        its instructions (default: the episode id); evaluate passes the episode without its variant,
        so that two checkpoints are not told the same moves in different words (same weights scored
        61.2% and 52.5% under two names, every episode worded differently)."""
        self._station = environment.station
        self._sim_episode = environment.sim_episode()
        self._wording_key = wording_key or self._sim_episode.episode_id
        # Labelled with the objects where they were at the start, as the recorder stores them for
        # `annotate`: every step re-labels the whole history, and with the objects where they are
        # now, a grasp recomputed once its item is up at the shelf "held" the shelf instead.
        self._begin_plan()
        self._asked, self._asked_from, self._moved, self._asked_again = None, None, False, False
        self._reach = _ReachCounts()

    def _begin_plan(self) -> None:
        """The scene as it is now is where the telling starts: its objects, no history."""
        station = self._station
        self._scene_objects = tuple(station.task.scene_objects(station))
        self._expected_at = {body: station.body_pose(body)[:2, 3].copy()
                             for body in station.task.loose_items(station.variation)}
        self._was_held, self._history = set(), []

    def _replanned(self) -> bool:
        """Plan again in the robot's own scene when a loose item lies elsewhere, out of the hand."""
        station, carrying = self._station, not self._asked.gripper_open
        hand = station.arm.get_state()
        shut_on_nothing = not hand.gripper_open and hand.gripper_width_m < SHUT_M
        moved = []
        for body, xy in self._expected_at.items():
            now = station.body_pose(body)[:2, 3]
            if station.task.holding(station, body):
                self._expected_at[body] = now.copy()
                self._was_held.add(body)
            elif (np.linalg.norm(now - xy) > DISPLACED_M
                  or (carrying and (body in self._was_held or shut_on_nothing))):
                moved.append(body)
        if not moved:
            return False
        logger.info("%s: %s out of the hand and moved: planned again where it lies", self._sim_episode.episode_id,
                    ", ".join(moved))
        self.expert.replan(self._sim_episode.episode_id, list(station.expert_keyframes()))
        self._begin_plan()
        self._reach.replans += 1
        return True

    @property
    def asked(self) -> Waypoint | None:
        """The expert keyframe the last instruction described (None before the first)."""
        return self._asked

    @property
    def asking_again(self) -> bool:
        """The last instruction asked again for a keyframe the arm had missed (a retry)."""
        return self._asked_again

    def reach_counts(self) -> dict[str, int]:
        """This episode's motions so far, judged when the next instruction is written: how many
        reached the keyframe they were told on the first try, and after a miss (does the actor
        follow a correction?). The last motion of an episode has no judge and is not counted."""
        return dataclasses.asdict(self._reach)

    # ---------------------------------------------------------------- what the robot loop calls
    def before_step(self, observation: Observation, goal: str) -> str | None:
        """The instruction to send with this step's request (oracle), or None to let the supervisor speak."""
        if self.mode != "oracle":
            return None
        texts = self._texts(observation, goal)
        return None if texts is None else texts[0]

    def review(self, observation: Observation, goal: str, instruction: str) -> str | None:
        """The scripted human's correction of the supervisor's `instruction`, or None when it is right."""
        if self.mode != "human":
            return None
        texts = self._texts(observation, goal)
        if texts is None:
            return None
        rich, simple = texts
        names = [o.name for o in self._objects()]
        return None if instructions_agree(instruction, rich, names) else simple

    def executed(self, observation: Observation, waypoint: Waypoint) -> None:
        """The loop executed `waypoint` from `observation`."""
        self._history.append(Step.from_observation(observation, waypoint))
        self._moved = True

    # ---------------------------------------------------------------- internals
    def _objects(self):
        return self._scene_objects

    def _texts(self, observation: Observation, goal: str) -> tuple[str, str] | None:
        """(rich, simple) instruction of the expert's next move from `observation`; None when the
        expert has nothing left to do (the task predicate decides then)."""
        request = StepRequest(request_id="instructor", session=self._sim_episode.episode_id, deadline_s=math.inf,
                              goal=goal, prev_instruction="", operator_instruction=None, observation=observation,
                              episode=self._sim_episode)
        replanned = self._asked is not None and self._replanned()
        reply = self.expert.step(request)
        if reply.waypoint is None:
            return None
        reason = ""
        if self._moved and self._asked is not None:
            reached = self.expert.done(observation, self._asked, self._asked_from)
            self._reach.count(retry=self._asked_again, reached=reached)
            # A new plan's first keyframe is a first try, and what the last motion missed is moot.
            self._asked_again = not reached and not replanned
            if not reached and not replanned:
                reason = failure_reason(as_waypoint(observation), self._asked) or ""
        self._asked, self._asked_from, self._moved = reply.waypoint, as_waypoint(observation), False
        current = Step.from_observation(observation, reply.waypoint, failure_reason=reason)
        objects = self._objects()
        episode = Episode(info=EpisodeInfo(task=self._sim_episode.task, goal=goal), steps=(*self._history, current))
        contexts = step_contexts(episode, objects)
        ctx, prev = contexts[-1], (contexts[-2] if len(contexts) > 1 else None)
        rng = step_rng(self.seed, self._wording_key, ctx.index)
        rich, _ = rich_instructions(ctx, objects, rng, prev)
        return rich, simple_instruction(ctx)

    def close(self) -> None:
        self.expert.close()

