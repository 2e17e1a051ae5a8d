"""The terminal console for recording on a real Panda: the person guides the arm in free-drive.

Keys (single key presses, no Enter):

    k  keyframe: keep the current pose         o / c  open / close the gripper (a keyframe too)
    p  start the next perturbation rollout     m      mark the recovery pose reached
    a  let the arm move to the proposed pose   s      save the demo (it ends here)
    x  discard the episode                     r      discard and re-record it at once
    q  quit (saved episodes are kept)          y / n  answer a question

A live status line shows the episode, the keyframes so far, the last pose and, while the person
guides the arm to a proposed perturbed (or recovery) pose, how far the arm still is from it.
Keyframes are also proposed automatically with the PerAct rule (racer_real.dataset.keyframes):
a gripper change is always one, and when the arm comes to rest the line says so, [k] keeps it
(`auto_keyframes=True` keeps every proposal).

`ConsoleOperator` implements the recorder's `Operator`, so the demo and perturbation protocol is
the one the twin runs (protocol.py). The devices are `racer_real.hardware`'s, imported only here.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import select
import sys
import time
from collections.abc import Iterator
from typing import IO, Protocol

import numpy as np

from racer_real.contracts import ArmState, Observation, Waypoint, matrix_to_quat_xyzw
from racer_real.dataset import Domain, EpisodeInfo, EpisodeStore
from racer_real.dataset.keyframes import discover_keyframes
from racer_real.dataset.schema import rotation_angle_deg
from racer_real.errors import ConfigError
from racer_real.recorder.operator import EpisodeAborted, Keyframe, Operator, OperatorQuit, SceneSpec
from racer_real.tasks import get_task

logger = logging.getLogger(__name__)

HELP = ("[k] keyframe  [o]/[c] gripper open/close  [p] start perturbation  [m] mark recovery  "
        "[a] arm moves there  [s] save  [x] discard  [r] re-record  [q] quit")


class KeySource(Protocol):
    def poll(self, timeout_s: float) -> str | None:
        """The next key pressed within `timeout_s`, or None."""


class TerminalKeys:
    """Single key presses from a terminal (cbreak mode while in use) or from any readable stream."""

    def __init__(self, stream: IO = sys.stdin):
        self._stream = stream
        self._saved = None

    def __enter__(self) -> "TerminalKeys":
        if self._stream.isatty():
            import termios
            import tty

            self._saved = termios.tcgetattr(self._stream.fileno())
            tty.setcbreak(self._stream.fileno())
        return self

    def __exit__(self, *exc) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(self._stream.fileno(), termios.TCSADRAIN, self._saved)
            self._saved = None

    def poll(self, timeout_s: float) -> str | None:
        ready, _, _ = select.select([self._stream], [], [], max(0.0, timeout_s))
        if not ready:
            return None
        key = os.read(self._stream.fileno(), 1).decode(errors="ignore")
        if key == "":
            raise OperatorQuit("the console's input closed")
        return key.lower()


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConsoleConfig:
    rest_velocity_rad_s: float = 0.1  # PerAct: all joints slower than this = the arm is at rest
    rest_cooldown_frames: int = 4  # PerAct's cooldown after a stop
    proposal_min_move_m: float = 0.01  # a rest is proposed only this far from the last keyframe
    auto_keyframes: bool = False  # True: keep every proposed keyframe without a key press
    reach_tolerance_m: float = 0.01  # "there" when this close to a proposed pose...
    reach_tolerance_deg: float = 5.0  # ...and this close in rotation (the perturbation's own 1 cm / 5 deg)
    status_period_s: float = 0.1  # status line refresh
    freedrive_period_s: float = 0.02

    def __post_init__(self):
        if min(self.rest_velocity_rad_s, self.reach_tolerance_m, self.reach_tolerance_deg,
               self.status_period_s, self.freedrive_period_s) <= 0:
            raise ConfigError("console tolerances and periods must be positive")


class RestDetector:
    """Proposes a keyframe when the guided arm comes to rest, with PerAct's `discover_keyframes`."""

    WINDOW = 8  # frames kept: enough for the rule's look-back/ahead around one frame

    def __init__(self, config: ConsoleConfig):
        self.config = config
        self._states: list[ArmState] = []
        self._last_kept: np.ndarray | None = None

    def keep(self, X_BaseEE: np.ndarray) -> None:
        """A keyframe was taken here: the next proposal must be somewhere else."""
        self._last_kept = np.asarray(X_BaseEE)[:3, 3].copy()

    def update(self, state: ArmState) -> bool:
        self._states = (self._states + [state])[-self.WINDOW:]
        if len(self._states) < self.WINDOW:
            return False
        q = np.array([s.joint_positions for s in self._states])
        t = np.array([s.timestamp_s for s in self._states])
        dt = np.maximum(np.diff(t), 1e-6)[:, None]
        velocities = np.vstack([np.zeros(7), np.diff(q, axis=0) / dt])  # (WINDOW, 7) rad/s
        found = discover_keyframes([s.gripper_open for s in self._states], velocities,
                                   self.config.rest_velocity_rad_s, self.config.rest_cooldown_frames)
        judged = self.WINDOW - 3  # the rule looks two frames ahead: judge the frame before them
        at_rest = judged in found
        position = self._states[judged].X_BaseEE[:3, 3]
        moved = self._last_kept is None or np.linalg.norm(position - self._last_kept) >= self.config.proposal_min_move_m
        return bool(at_rest and moved)


def pose_text(X: np.ndarray) -> str:
    p = np.asarray(X)[:3, 3] * 1000
    return f"({p[0]:.0f}, {p[1]:.0f}, {p[2]:.0f}) mm"


def distance_to(X: np.ndarray, target: Waypoint) -> tuple[float, float]:
    """(metres, degrees) from the pose X to the target's pose."""
    X = np.asarray(X)
    return (float(np.linalg.norm(X[:3, 3] - target.position)),
            rotation_angle_deg(matrix_to_quat_xyzw(X[:3, :3]), target.quat_xyzw))


class ConsoleOperator(Operator):
    """A person at a real Panda (free-drive) with a calibrated RealSense, keys from `keys`."""

    domain = Domain.REAL

    def __init__(self, *, arm, camera, X_BaseCamera: np.ndarray, calibration_ref: str, keys: KeySource,
                 task: str, variation: int = 0, episode_number: int = 0, config: ConsoleConfig = ConsoleConfig(),
                 out: IO = sys.stderr):
        self.arm, self.camera, self.keys, self.out = arm, camera, keys, out
        self.X_BaseCamera = np.asarray(X_BaseCamera, dtype=float)
        self.calibration_ref = calibration_ref
        self.task = get_task(task)
        variations = self.task.variations()
        if not 0 <= variation < len(variations):
            raise ConfigError(f"task {task} has variations 0..{len(variations) - 1}, got {variation}")
        self.variation = variations[variation]
        self.config = config
        self.episode_number = episode_number
        self.keyframes = 0
        self._last_line = 0.0

    # -- the status line -----------------------------------------------------------------------------
    def status(self, text: str) -> None:
        self.out.write("\r\033[K" + text + "\n")
        self.out.flush()

    def _line(self, state: ArmState, extra: str = "", force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_line < self.config.status_period_s:
            return
        self._last_line = now
        gripper = "open" if state.gripper_open else "closed"
        self.out.write(f"\r\033[Kepisode {self.episode_number}  keyframes {self.keyframes}  "
                       f"pose {pose_text(state.X_BaseEE)}  gripper {gripper}  {extra}")
        self.out.flush()

    def _wait_key(self, allowed: str, prompt: str) -> str:
        self.status(prompt)
        while True:
            key = self.keys.poll(1.0)
            if key is None:
                continue
            if key == "q":
                raise OperatorQuit("quit from the console")
            if key in allowed:
                return key

    # -- Operator ----------------------------------------------------------------------------------
    def begin(self, scene: SceneSpec) -> EpisodeInfo:
        self.keyframes = 0
        key = self._wait_key("sp\r\nx", f"set up the scene: {self.variation.goal}; arm at its start pose. "
                                      "[s]/[p] start  [x] skip  [q] quit")
        if key == "x":
            raise EpisodeAborted("skipped by the operator")
        return EpisodeInfo(task=self.task.name, goal=self.variation.goal, variation=self.variation.index,
                           domain=Domain.REAL, calibration_ref=self.calibration_ref, seed=scene.seed)

    def observe(self) -> Observation:
        return Observation.from_parts(self.camera.capture(), self.arm.get_state(), self.X_BaseCamera,
                                      self.calibration_ref)

    def _capture(self, state: ArmState, gripper_open: bool, detector: RestDetector | None = None) -> Keyframe:
        """The keyframe at the current pose: action = this pose with `gripper_open`; the gripper is
        moved after the pose is taken (a waypoint's gripper acts at its pose), then observed."""
        action = Waypoint.from_pose(state.X_BaseEE, gripper_open=gripper_open, ignore_collision=False)
        if gripper_open != state.gripper_open:
            self.arm.set_gripper(gripper_open)
        self.keyframes += 1
        if detector is not None:
            detector.keep(state.X_BaseEE)
        return Keyframe(action=action, observation=self.observe())

    def demonstrate(self) -> Iterator[Keyframe]:
        self.status(HELP)
        detector = RestDetector(self.config)
        while True:
            with self.arm.free_drive(self.config.freedrive_period_s) as drive:
                keyframe = None
                for state in drive.states():
                    proposed = detector.update(state)
                    key = self.keys.poll(0.0)
                    if key in ("x", "r"):
                        raise EpisodeAborted("discarded by the operator", retry=key == "r")
                    if key == "q":
                        raise OperatorQuit("quit from the console")
                    if key == "s":
                        self.status(f"demo ends after {self.keyframes} keyframes")
                        return
                    if key in ("o", "c"):
                        keyframe = self._capture(state, key == "o", detector)
                    elif key == "k" or (proposed and self.config.auto_keyframes):
                        keyframe = self._capture(state, state.gripper_open, detector)
                    if keyframe is not None:
                        break
                    self._line(state, "at rest: [k] keeps this keyframe" if proposed else "", force=proposed)
            self.status(f"keyframe {self.keyframes} at {pose_text(keyframe.observation.X_BaseEE)}")
            yield keyframe  # outside free-drive: the arm holds still while the step is written

    def replay(self, waypoint: Waypoint) -> Observation:
        result = self.arm.execute(waypoint)
        if result.status.value != "reached":
            self.status(f"replayed keyframe ended {result.status.value}, {1000 * result.position_error_m:.0f} mm off")
        return self.observe()

    def guide(self, target: Waypoint, role: str) -> Keyframe:
        mark = "m" if role == "recovery" else "k"
        self.status(f"{role}: guide the arm to {pose_text(target.pose())}, gripper "
                    f"{'open' if target.gripper_open else 'closed'}; [{mark}] when there, [a] the arm moves itself")
        with self.arm.free_drive(self.config.freedrive_period_s) as drive:
            for state in drive.states():
                metres, degrees = distance_to(state.X_BaseEE, target)
                there = metres <= self.config.reach_tolerance_m and degrees <= self.config.reach_tolerance_deg
                key = self.keys.poll(0.0)
                if key in ("x", "r"):
                    raise EpisodeAborted("discarded by the operator", retry=key == "r")
                if key == "q":
                    raise OperatorQuit("quit from the console")
                if key in (mark, "k"):
                    return self._capture(state, target.gripper_open)
                if key == "a":
                    break
                self._line(state, f"{role}: {1000 * metres:.0f} mm, {degrees:.0f} deg to go"
                                  + ("  THERE" if there else ""))
        self.arm.execute(target)  # free-drive left: the arm moves itself (and sets the gripper)
        self.keyframes += 1
        return Keyframe(action=target, observation=self.observe())

    def succeeded(self) -> bool:
        return self._wait_key("yn", "did the task succeed? [y]/[n]") == "y"


# ---- the command's real-hardware session ----------------------------------------------------------

def _calibration(args, serial: str | None):
    from racer_real.calibration import calibration_path, load_calibration

    if args.calibration is not None:
        return load_calibration(args.calibration, expected_serial=serial)
    if not serial:
        raise ConfigError("the --camera-file recording names no camera serial: pass --calibration FILE "
                          "(the calibration of the camera that made the recording)")
    return load_calibration(calibration_path(serial, args.calibration_dir), expected_serial=serial)


def run_real_session(args, store: EpisodeStore, tasks: tuple[str, ...], config) -> dict:
    """The command's real-hardware branch: one task, demos until --demos are stored or [q]."""
    from racer_real.recorder.protocol import META_KEY, record_demo, record_perturbations, recorded, task_counts

    if len(tasks) != 1:
        raise ConfigError(f"on real hardware record one task at a time (--task NAME), not {', '.join(tasks)}")
    if not args.robot_ip:
        raise ConfigError("real recording needs the arm: pass --robot-ip")
    if not (args.camera_serial or args.camera_file):
        raise ConfigError("real recording needs the camera: pass --camera-serial or --camera-file")
    calibration = _calibration(args, args.camera_serial) if args.camera_serial or args.calibration else None
    (task,) = tasks
    from racer_real.hardware.cli import open_arm, open_camera

    camera, arm = open_camera(args), open_arm(args)
    start = task_counts(store, task)
    with contextlib.ExitStack() as stack:
        stack.enter_context(camera)
        calibration = calibration or _calibration(args, camera.serial or None)
        stack.enter_context(arm)
        keys = stack.enter_context(TerminalKeys())
        operator = ConsoleOperator(arm=arm, camera=camera, X_BaseCamera=calibration.X_BaseCamera,
                                   calibration_ref=str(calibration.path), keys=keys, task=task,
                                   variation=args.variation or 0, episode_number=store.next_index())
        try:
            for demo in recorded(store).get(task, {}).values():  # rollouts an earlier session left unfinished
                if len(demo.slots) < config.perturbations:
                    episode = store.load(demo.episode_id)
                    record_perturbations(operator, store, episode, config, demo_index=demo.demo_index,
                                         seed=int(episode.info.meta[META_KEY]["perturbation_seed"]),
                                         done_slots=demo.slots)
            while True:
                done = recorded(store).get(task, {})
                missing = [i for i in range(args.demos) if i not in done]
                if not missing:
                    break
                demo_index = missing[0]
                operator.episode_number = store.next_index()
                try:
                    demo_id = record_demo(operator, store, SceneSpec(task=task, variation=args.variation),
                                          demo_index=demo_index, attempt=0, perturbation_seed=args.seed)
                except EpisodeAborted as e:
                    operator.status(f"{e}{': recording it again' if e.retry else ''}")
                    continue
                if demo_id is None or not config.perturbations:
                    continue
                operator.status(f"saved {demo_id}; now {config.perturbations} perturbation rollouts")
                record_perturbations(operator, store, store.load(demo_id), config, seed=args.seed,
                                     demo_index=demo_index)
        except OperatorQuit as e:
            operator.status(str(e))
    after = task_counts(store, task)
    return {"tasks": {task: {**after, "written": {k: after[k] - start[k] for k in after}}}, "errors": [], "ok": True}

