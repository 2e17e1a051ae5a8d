"""The robot-side loop (openpi `Runtime` style: everything injected).

One step: observe -> ask the policy server -> check the waypoint -> execute -> log. Rules:
- a motion is never resent: after any failure to get a reply (server gone, stalled, restarted,
  refused) the arm is told to hold (`arm.stop()`), and the loop re-observes and asks again,
  which sends a new request id (`PolicyClient` never resends either);
- every waypoint passes the robot's own `WaypointValidator` before the arm moves;
- the supervisor's ask-for-help, the operator's abort, a refused waypoint, the step limit, a server
  gone for longer than `max_server_loss_s` and, in the twin, the task predicate end the episode.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import time

import numpy as np

from racer_real.errors import ConfigError, DeviceError, ProtocolError, SafetyLimitError, UnreachableError
from racer_real.runtime.console import Command, CommandKind, Console
from racer_real.runtime.environment import Environment
from racer_real.runtime.episode_log import EpisodeLog
from racer_real.runtime.safety import WaypointValidator
from racer_real.serving.errors import (AuthenticationError, ServerRejectedError, ServerUnavailableError,
                                       SessionLostError)

logger = logging.getLogger(__name__)

# Refusals that say "ask again with a new observation", not "this request is wrong".
_TRANSIENT_CODES = {"busy", "deadline_expired", "duplicate_request", "unknown_session"}


class Outcome(str, enum.Enum):
    SUCCESS = "success"  # the task predicate holds (twin) or the operator said `done`
    ASKED_FOR_HELP = "asked_for_help"  # the supervisor judged the scene beyond recovery
    ABORTED = "aborted"  # the operator's `abort`
    STEP_LIMIT = "step_limit"
    REFUSED = "refused"  # a waypoint failed the robot's safety check, or the arm refused it
    SERVER_LOST = "server_lost"  # no reply for longer than max_server_loss_s
    REJECTED = "rejected"  # the server kept refusing our requests
    ARM_ERROR = "arm_error"


@dataclasses.dataclass(frozen=True, kw_only=True)
class LoopConfig:
    max_steps: int = 25  # motions per episode (the paper's tasks need 6-12 keyframes)
    max_server_loss_s: float = 60.0  # give up when the server has not answered for this long
    retry_pause_s: float = 0.2  # between asks while the server is gone (the client's timeout comes first)
    max_rejections: int = 3  # consecutive non-transient refusals before the episode stops
    pause_poll_s: float = 0.1

    def __post_init__(self):
        if self.max_steps < 1 or self.max_server_loss_s <= 0 or self.retry_pause_s < 0 or self.max_rejections < 1:
            raise ConfigError("max_steps and max_rejections must be >= 1, max_server_loss_s > 0, retry_pause_s >= 0")


@dataclasses.dataclass(kw_only=True)
class EpisodeResult:
    outcome: Outcome
    success: bool | None  # None on hardware without the operator's `done`
    goal: str
    motions: int  # waypoints executed
    requests: int  # step requests sent
    holds: int  # times the arm was told to hold because no usable reply came
    interventions: int = 0  # supervisor instructions the instructor replaced (RACER+H)
    message: str = ""
    step_timings_ms: list[dict] = dataclasses.field(default_factory=list)
    log_folder: str | None = None

    def summary(self) -> dict:
        d = dataclasses.asdict(self)
        d["outcome"] = self.outcome.value
        return d


class RobotLoop:
    def __init__(self, environment: Environment, client, validator: WaypointValidator, console: Console,
                 log: EpisodeLog | None = None, config: LoopConfig = LoopConfig(), instructor=None):
        """`instructor` (the twin's scripted instructor, `racer_real.evaluation.instructor`) may give
        each step's instruction itself (`before_step`) or correct the supervisor's (`review`, RACER+H)."""
        self.env, self.client, self.validator = environment, client, validator
        self.console, self.log, self.config = console, log, config
        self.instructor = instructor

    def _event(self, kind: str, **fields) -> None:
        if self.log is not None:
            self.log.event(kind, **fields)

    def _hold(self, reason: str, waited_s: float) -> None:
        self.env.arm.stop()
        logger.warning("holding the arm: %s", reason)
        self.console.say(f"[hold] {reason}")
        self._event("hold", reason=reason, waited_s=round(waited_s, 4))

    def run(self, goal: str | None = None) -> EpisodeResult:
        goal = goal or self.env.goal
        r = EpisodeResult(outcome=Outcome.STEP_LIMIT, success=None, goal=goal, motions=0, requests=0, holds=0,
                          log_folder=str(self.log.folder) if self.log else None)
        self._event("start", goal=goal, episode=dataclasses.asdict(e) if (e := self.env.sim_episode()) else None,
                    server=self._server_info(), config=dataclasses.asdict(self.config))
        try:
            self._episode(r)
        finally:
            if r.success is None:
                r.success = self.env.success()
            if self.log is not None:  # the scene as the episode left it, for the replay's last frame
                final = self.env.observe()
                self.log.event("final", goal=r.goal, images=self.log.images("final", final.rgb, final.depth_m))
            self._event("end", outcome=r.outcome.value, success=r.success, steps=r.motions, requests=r.requests,
                        holds=r.holds, message=r.message)
            self.console.say(f"[end] {r.outcome.value} (success: {r.success}) after {r.motions} motions")
        return r

    def _server_info(self):
        info = getattr(self.client, "server_info", None)
        return None if info is None else {"server_id": info.server_id, "model_ids": info.model_ids}

    def _episode(self, r: EpisodeResult) -> None:
        c = self.config
        prev_instruction, override = "", None
        rejections, last_contact = 0, time.monotonic()
        while r.motions < c.max_steps:
            for command in self.console.poll(r.motions):
                stop, override = self._command(command, r, override)
                if stop:
                    return
            t0 = time.perf_counter()
            observation = self.env.observe()
            if override is None and self.instructor is not None:
                override = self.instructor.before_step(observation, r.goal)
            t_obs = time.perf_counter()
            r.requests += 1
            try:
                reply = self.client.step(observation, r.goal, prev_instruction, operator_instruction=override,
                                         episode=self.env.sim_episode())
            except AuthenticationError:
                raise
            except (ServerUnavailableError, SessionLostError, ServerRejectedError) as e:
                waited = time.perf_counter() - t_obs
                r.holds += 1
                self._hold(str(e), waited)
                transient = not isinstance(e, ServerRejectedError) or e.code in _TRANSIENT_CODES
                if not transient:
                    rejections += 1
                    if rejections >= c.max_rejections:
                        r.outcome, r.message = Outcome.REJECTED, str(e)
                        return
                elif time.monotonic() - last_contact > c.max_server_loss_s:
                    r.outcome, r.message = Outcome.SERVER_LOST, f"no reply for {c.max_server_loss_s} s: {e}"
                    return
                time.sleep(c.retry_pause_s)
                continue
            except ProtocolError as e:  # a malformed reply (e.g. non-finite numbers): never execute it
                r.holds += 1
                self._hold(str(e), time.perf_counter() - t_obs)
                r.outcome, r.message = Outcome.REFUSED, str(e)
                self._event("refused", by="client", reason=str(e))
                return
            t_reply = time.perf_counter()
            rejections, last_contact = 0, time.monotonic()
            if override is None and self.instructor is not None:
                correction = self.instructor.review(observation, r.goal, reply.instruction)
                if correction:  # ask again with the human's instruction (a new request: nothing is resent)
                    r.interventions += 1
                    self._event("intervention", supervisor_instruction=reply.instruction, instruction=correction,
                                request_id=reply.request_id)
                    self.console.say(f"[human] {correction}  (instead of: {reply.instruction})")
                    override = correction
                    continue
            record = {"index": r.motions, "request_id": reply.request_id, "goal": r.goal,
                      "prev_instruction": prev_instruction, "operator_instruction": override,
                      "assessment": reply.assessment, "instruction": reply.instruction,
                      "ask_for_help": reply.ask_for_help, "waypoint": reply.raw_waypoint,
                      "ee_position": observation.ee_position, "gripper_open": observation.gripper_open}
            self.console.say(f"[{r.motions + 1}] {reply.instruction}  ({reply.assessment})")
            if reply.ask_for_help:
                self.env.arm.stop()
                self._log_step(record, observation, t0, t_obs, t_reply, reply, None, None)
                r.outcome, r.message = Outcome.ASKED_FOR_HELP, reply.assessment
                return
            try:
                raw = reply.raw_waypoint if reply.raw_waypoint is not None else reply.waypoint.to_array()
                waypoint = self.validator.check(np.asarray(raw), observation.X_BaseEE)
            except SafetyLimitError as e:
                self.env.arm.stop()
                record["refused"] = str(e)
                self._log_step(record, observation, t0, t_obs, t_reply, reply, time.perf_counter(), None)
                self._event("refused", by="validator", reason=str(e), request_id=reply.request_id)
                r.outcome, r.message = Outcome.REFUSED, str(e)
                return
            t_valid = time.perf_counter()
            try:
                motion = self.env.arm.execute(waypoint)
            except (SafetyLimitError, UnreachableError) as e:  # the arm refused before moving
                record["refused"] = str(e)
                self._log_step(record, observation, t0, t_obs, t_reply, reply, t_valid, None)
                self._event("refused", by="arm", reason=str(e), request_id=reply.request_id)
                r.outcome, r.message = Outcome.REFUSED, str(e)
                return
            except DeviceError as e:
                r.outcome, r.message = Outcome.ARM_ERROR, str(e)
                self._event("arm_error", reason=str(e), request_id=reply.request_id)
                return
            r.motions += 1
            if self.instructor is not None:
                self.instructor.executed(observation, waypoint)
            record["motion"] = {"status": motion.status.value, "position_error_m": motion.position_error_m,
                                "rotation_error_deg": motion.rotation_error_deg, "duration_s": motion.duration_s}
            r.step_timings_ms.append(self._log_step(record, observation, t0, t_obs, t_reply, reply, t_valid,
                                                    time.perf_counter()))
            prev_instruction, override = reply.instruction, None
            if self.env.success():
                r.outcome, r.success = Outcome.SUCCESS, True
                return
        r.outcome, r.message = Outcome.STEP_LIMIT, f"{c.max_steps} motions without reaching the goal"

    def _command(self, command: Command, r: EpisodeResult, override):
        """Apply one operator command; returns (stop the episode?, the pending override)."""
        self._event("operator", command=command.kind.value, text=command.text)
        if command.kind is CommandKind.INSTRUCTION:
            return False, command.text
        if command.kind is CommandKind.GOAL:
            r.goal = command.text
            self.env.change_goal(command.text)
            self.console.say(f"[goal] {command.text}")
            return False, override
        if command.kind is CommandKind.ABORT:
            self.env.arm.stop()
            r.outcome, r.message = Outcome.ABORTED, "the operator aborted the episode"
            return True, override
        if command.kind is CommandKind.DONE:
            self.env.arm.stop()
            r.outcome, r.success, r.message = Outcome.SUCCESS, True, "the operator judged the task achieved"
            return True, override
        if command.kind is CommandKind.PAUSE:
            self.env.arm.stop()
            self.console.say("[paused] type `resume` or `abort`")
            while True:
                time.sleep(self.config.pause_poll_s)
                for later in self.console.poll(r.motions):
                    if later.kind is CommandKind.RESUME:
                        self._event("operator", command="resume", text="")
                        return False, override
                    stop, override = self._command(later, r, override)
                    if stop:
                        return True, override
        return False, override  # a stray `resume`

    def _log_step(self, record: dict, observation, t0, t_obs, t_reply, reply, t_valid, t_exec) -> dict:
        timings = {"observe_ms": (t_obs - t0) * 1e3, "round_trip_ms": (t_reply - t_obs) * 1e3,
                   **{f"server.{k}": v for k, v in reply.timings_ms.items() if k != "round_trip_ms"}}
        if "server_ms" in reply.timings_ms:
            timings["transport_ms"] = timings["round_trip_ms"] - reply.timings_ms["server_ms"]
        if t_valid is not None:
            timings["validate_ms"] = (t_valid - t_reply) * 1e3
        if t_exec is not None:
            timings["execute_ms"] = (t_exec - t_valid) * 1e3
            timings["step_ms"] = (t_exec - t0) * 1e3
        record["timings_ms"] = timings
        if self.log is not None:
            t_log = time.perf_counter()
            record["images"] = self.log.images(f"{record['index']:04d}", observation.rgb, observation.depth_m)
            timings["log_ms"] = (time.perf_counter() - t_log) * 1e3
            self.log.event("step", **record)
        return timings
