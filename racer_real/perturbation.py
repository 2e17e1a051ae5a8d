"""RACER's perturbation sampling: the mistakes injected at crucial keyframes, and their recoveries.

Follows the public RACER data-generation code (DESIGN.md, "Facts from the public RACER / RVT code"):

- alignment: the keyframe's position gets per-axis "Gaussian with a hole" noise (sigma 0.033 m,
  0.01 <= |n| < 0.10 m), half the time projected onto the plane perpendicular to the approach
  direction; its orientation is turned by |angle| in [pi/10, pi/3] about the approach direction;
  1/3 rotation only, 1/3 translation only, 1/3 both. One-step recovery.
- grasp: pulled back toward the alignment point by a fraction in [0.2, 0.5), half the time plus
  in-plane noise with 0.03 <= |n| < 0.05 m per axis. Two-step recovery: an intermediate waypoint
  2/4 - 3/4 along the approach path, then the expert keyframe.
- place: interpolated (position and orientation) toward the alignment point by [0.2, 0.8) with
  the gripper kept closed. One-step recovery.
- every mistake is redrawn until its position is inside the task bounds, and redrawn when it is
  within 1 cm and 5 degrees of the expert (too small to be a mistake).

Not in RACER: with `push_probability` a mistake is instead a push: the hand moves straight
(collision checks off) from the previous keyframe to a point 6-20 cm past one of the scene's
objects at that object's height, so it shoves fixtures, tips items over and sweeps things away:
the catastrophic scenes the supervisor must learn to ask for help in, which the paper's
distributions almost never produce (augmentation/ask_for_help.yaml). And with `from_prediction`
a policy's own wrong answer is the mistake (`augment --mistakes-from CKPT`).

Each axis of the hole noise is rejection-sampled on its own; since the axes are independent this
is the same distribution as the public code's redraw of the whole vector, without its ~10^4 draws
per grasp sample. All randomness comes from the `numpy.random.Generator` passed in.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np

from racer_real.config import deep_merge, load_dataclass, to_plain
from racer_real.contracts import SceneBounds, Waypoint, matrix_to_quat_xyzw, quat_xyzw_to_matrix
from racer_real.dataset.keyframes import CrucialKeyframe, CrucialKind, CrucialRules, find_crucial_keyframes
from racer_real.dataset.schema import grasp_angle_deg, rotation_angle_deg
from racer_real.errors import ConfigError, closest_names


@dataclasses.dataclass(frozen=True, kw_only=True)
class HoleNoise:
    """Per-axis noise n with lower <= |n| < upper: Gaussian(0, sigma) when sigma is set, else
    uniform magnitude with a random sign."""

    lower: float
    upper: float
    sigma: float | None = None

    def __post_init__(self):
        if not 0 <= self.lower < self.upper:
            raise ConfigError(f"noise bounds need 0 <= lower < upper, got lower={self.lower} upper={self.upper}")
        if self.sigma is not None and self.sigma <= 0:
            raise ConfigError(f"noise sigma must be positive, got {self.sigma}")

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        if self.sigma is None:
            return rng.uniform(self.lower, self.upper, size) * rng.choice([-1.0, 1.0], size)
        # the first `size` accepted draws of an i.i.d. stream: each axis is its own rejection sample
        accepted, need = [], size
        while need > 0:
            draws = rng.normal(0.0, self.sigma, max(64, 4 * need))
            ok = draws[(np.abs(draws) >= self.lower) & (np.abs(draws) < self.upper)][:need]
            accepted.append(ok)
            need -= ok.size
        return np.concatenate(accepted)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Fraction:
    """A fraction drawn uniformly in [lower, upper)."""

    lower: float
    upper: float

    def __post_init__(self):
        if not 0 <= self.lower < self.upper <= 1:
            raise ConfigError(f"a fraction range needs 0 <= lower < upper <= 1, got [{self.lower}, {self.upper})")

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.lower, self.upper))


@dataclasses.dataclass(frozen=True, kw_only=True)
class PerturbationConfig:
    """Every parameter of the sampling; the defaults are the public RACER code's."""

    alignment_translation: HoleNoise = HoleNoise(sigma=0.033, lower=0.01, upper=0.10)  # metres per axis
    alignment_rotation_rad: HoleNoise = HoleNoise(lower=math.pi / 10, upper=math.pi / 3)  # about the approach axis
    alignment_in_plane_probability: float = 0.5  # else the translation noise is in 3-D space
    alignment_mode_weights: tuple[float, float, float] = (1 / 3, 1 / 3, 1 / 3)  # rotation only, translation only, both
    rotate_alignment: bool = True  # False for round targets (jar lids): rotation says nothing there
    grasp_translation: HoleNoise = HoleNoise(sigma=0.33, lower=0.03, upper=0.05)  # in-plane, metres per axis
    grasp_interpolation: Fraction = Fraction(lower=0.2, upper=0.5)  # back toward the alignment point
    grasp_plane_probability: float = 0.5  # chance of adding in-plane noise to the pulled-back grasp
    place_interpolation: Fraction = Fraction(lower=0.2, upper=0.8)  # toward the alignment point, gripper closed
    intermediate_fraction: Fraction = Fraction(lower=0.5, upper=0.75)  # where on the approach path to back off to
    push_probability: float = 0.0  # chance a mistake is a push past a scene object instead (0: the paper's)
    push_past_m: tuple[float, float] = (0.06, 0.20)  # how far beyond the object's centre the push ends
    push_min_height_m: float = 0.03  # the push runs no lower than this (the fingers stay off the table)
    min_position_change_m: float = 0.01  # a mistake closer than this *and*...
    min_rotation_change_deg: float = 5.0  # ...this to the expert is dropped and redrawn
    bounds: SceneBounds = SceneBounds()  # mistakes are redrawn until their position is inside
    max_attempts: int = 10_000  # give up (ConfigError) when the bounds leave no room
    candidates_per_keyframe: int = 20  # augment: rollouts tried per crucial keyframe
    keep_per_keyframe: int = 5  # augment: successful rollouts kept per crucial keyframe
    crucial: CrucialRules = CrucialRules()
    task_overrides: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)  # task -> changed fields

    def __post_init__(self):
        if len(self.alignment_mode_weights) != 3 or min(self.alignment_mode_weights) < 0 \
                or sum(self.alignment_mode_weights) <= 0:
            raise ConfigError(f"alignment_mode_weights needs 3 non-negative weights, got {self.alignment_mode_weights}")
        for p in (self.alignment_in_plane_probability, self.grasp_plane_probability, self.push_probability):
            if not 0 <= p <= 1:
                raise ConfigError(f"probabilities must be in [0, 1], got {p}")
        if len(self.push_past_m) != 2 or not 0 <= self.push_past_m[0] < self.push_past_m[1]:
            raise ConfigError(f"push_past_m needs [lower, upper] with 0 <= lower < upper, got {list(self.push_past_m)}")
        if not self.rotate_alignment and self.alignment_mode_weights[1] == 0 and self.alignment_mode_weights[2] == 0:
            raise ConfigError("rotate_alignment is False and no translation mode has weight: nothing to sample")
        # (0 / 0: no sampled mistakes at all, for `augment --mistakes-from` with the policy's own only)
        if self.max_attempts < 1 or self.candidates_per_keyframe < self.keep_per_keyframe \
                or self.keep_per_keyframe < min(1, self.candidates_per_keyframe):
            raise ConfigError("need max_attempts >= 1 and candidates_per_keyframe >= keep_per_keyframe >= 1 "
                              "(or both 0), got "
                              f"{self.max_attempts}, {self.candidates_per_keyframe}, {self.keep_per_keyframe}")
        object.__setattr__(self, "task_overrides", {k: dict(v) for k, v in self.task_overrides.items()})
        for task in self.task_overrides:
            self.for_task(task)  # fail now, naming the task, rather than mid-augmentation

    def for_task(self, task: str) -> "PerturbationConfig":
        """This config with the task's overrides applied (unchanged for tasks without any)."""
        override = self.task_overrides.get(task)
        if not override:
            return self
        fields = [f.name for f in dataclasses.fields(self) if f.name != "task_overrides"]
        for key in override:
            if key not in fields:
                raise ConfigError(f"task_overrides.{task}: unknown key {key!r}; {closest_names(key, fields)}")
        base = to_plain(dataclasses.replace(self, task_overrides={}))
        return load_dataclass(PerturbationConfig, deep_merge(base, override), where=f"task_overrides.{task}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Perturbation:
    """One sampled mistake at a crucial keyframe and the actions that recover from it."""

    kind: CrucialKind
    keyframe_index: int  # the expert keyframe whose action is replaced by `mistake`
    expert: Waypoint
    mistake: Waypoint
    recovery: tuple[Waypoint, ...]  # (expert,) one-step; (intermediate, expert) two-step
    mode: str  # rotation | translation | rotation+translation | interpolation | interpolation+plane | push | policy
    position_offset_m: float
    rotation_offset_deg: float
    attempts: int  # draws it took (redraws: out of bounds or too close to the expert)

    @property
    def two_step(self) -> bool:
        return len(self.recovery) == 2


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues: rotation matrix of `angle_rad` about unit `axis`."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle_rad) * K + (1 - math.cos(angle_rad)) * K @ K


def slerp(q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (x, y, z, w); t = 0 gives q0."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + t * (q1 - q0)
    else:
        theta = math.acos(dot)
        q = (math.sin((1 - t) * theta) * q0 + math.sin(t * theta) * q1) / math.sin(theta)
    return q / np.linalg.norm(q)


def _with(w: Waypoint, **changes) -> Waypoint:
    return dataclasses.replace(w, **changes)


class PerturbationSampler:
    """Samples perturbations for one task's config, reproducibly from `rng`."""

    def __init__(self, config: PerturbationConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng

    def crucial_keyframes(self, keyframes: Sequence[Waypoint]) -> list[CrucialKeyframe]:
        return find_crucial_keyframes(keyframes, self.config.crucial, self.config.bounds)

    def sample(self, crucial: CrucialKeyframe, keyframes: Sequence[Waypoint],
               approach_path: Sequence[Waypoint] | None = None,
               objects: Sequence[np.ndarray] = ()) -> Perturbation:
        """A mistake for `crucial`; `approach_path` is the dense path from the previous keyframe to a
        grasp (for the two-step recovery), the straight segment between them when not given;
        `objects` are the scene objects' positions a push (`push_probability`) may aim at."""
        expert = keyframes[crucial.index]
        outside = too_small = 0
        push = self.config.push_probability if len(objects) else 0.0
        for attempt in range(1, self.config.max_attempts + 1):
            # (no draw at all when pushes are off: the paper's random stream stays as it was)
            if push > 0 and self.rng.random() < push:
                mistake, mode = self._push(keyframes[crucial.index - 1], expert, objects)
            elif crucial.kind is CrucialKind.ALIGNMENT:
                mistake, mode = self._alignment(expert, keyframes[crucial.target_index])
            elif crucial.kind is CrucialKind.GRASP:
                mistake, mode = self._grasp(expert, keyframes[crucial.reference_index])
            else:
                mistake, mode = self._place(expert, keyframes[crucial.reference_index])
            offset_m = float(np.linalg.norm(mistake.position - expert.position))
            offset_deg = rotation_angle_deg(mistake.quat_xyzw, expert.quat_xyzw)
            if not self.config.bounds.contains(mistake.position):
                outside += 1
                continue
            if offset_m < self.config.min_position_change_m and offset_deg < self.config.min_rotation_change_deg:
                too_small += 1
                continue
            if crucial.kind is CrucialKind.GRASP and mode != "push":
                path = approach_path or (keyframes[crucial.index - 1], expert)
                recovery = (self.intermediate(path), expert)
            else:
                recovery = (expert,)
            return Perturbation(kind=crucial.kind, keyframe_index=crucial.index, expert=expert, mistake=mistake,
                                recovery=recovery, mode=mode, position_offset_m=offset_m,
                                rotation_offset_deg=offset_deg, attempts=attempt)
        causes = []
        if outside:
            causes.append(f"{outside} fell outside the bounds {self.config.bounds} (widen them or lower the noise)")
        if too_small:
            causes.append(f"{too_small} moved less than {self.config.min_position_change_m} m and "
                          f"{self.config.min_rotation_change_deg} deg from the expert (the keyframe and its reference "
                          f"pose nearly coincide: raise the noise or lower the minimum change)")
        raise ConfigError(f"no {crucial.kind.value} perturbation of keyframe {crucial.index} at "
                          f"{np.round(expert.position, 3).tolist()} in {self.config.max_attempts} draws: "
                          + "; ".join(causes))

    def from_prediction(self, crucial: CrucialKeyframe, keyframes: Sequence[Waypoint],
                        predicted: Waypoint) -> Perturbation | None:
        """A policy's own answer for `crucial` as the mistake (DAgger-style: the failure states the
        policy itself meets at test time), recovered as the sampled mistakes are. None when the
        answer is right (within the minimum change of the expert, a half-turned grasp being the same
        grasp, and the same gripper action) or outside the bounds (the robot's checks refuse it).
        Draws from the generator only for a grasp's intermediate waypoint."""
        expert = keyframes[crucial.index]
        offset_m = float(np.linalg.norm(predicted.position - expert.position))
        offset_deg = grasp_angle_deg(predicted.quat_xyzw, expert.quat_xyzw)
        if not self.config.bounds.contains(predicted.position):
            return None
        if offset_m < self.config.min_position_change_m and offset_deg < self.config.min_rotation_change_deg \
                and predicted.gripper_open == expert.gripper_open:
            return None
        recovery = (expert,)
        if crucial.kind is CrucialKind.GRASP:
            recovery = (self.intermediate((keyframes[crucial.index - 1], expert)), expert)
        return Perturbation(kind=crucial.kind, keyframe_index=crucial.index, expert=expert, mistake=predicted,
                            recovery=recovery, mode="policy", position_offset_m=offset_m,
                            rotation_offset_deg=offset_deg, attempts=1)

    def sample_all(self, keyframes: Sequence[Waypoint], per_keyframe: int | None = None,
                   approach_paths: Mapping[int, Sequence[Waypoint]] | None = None) -> list[Perturbation]:
        """`per_keyframe` (default: candidates_per_keyframe) candidates for every crucial keyframe."""
        n = self.config.candidates_per_keyframe if per_keyframe is None else per_keyframe
        paths = approach_paths or {}
        return [self.sample(c, keyframes, paths.get(c.index)) for c in self.crucial_keyframes(keyframes)
                for _ in range(n)]

    def intermediate(self, path: Sequence[Waypoint]) -> Waypoint:
        """A waypoint 2/4 - 3/4 of the way along `path`, collision-aware."""
        if len(path) < 2:
            raise ValueError("an approach path needs at least two waypoints")
        t = self.config.intermediate_fraction.sample(self.rng) * (len(path) - 1)
        i = min(int(t), len(path) - 2)
        a, b, u = path[i], path[i + 1], t - i
        return Waypoint(position=(1 - u) * a.position + u * b.position, quat_xyzw=slerp(a.quat_xyzw, b.quat_xyzw, u),
                        gripper_open=a.gripper_open, ignore_collision=False)

    # ---- the three kinds --------------------------------------------------------------
    def _alignment(self, expert: Waypoint, target: Waypoint) -> tuple[Waypoint, str]:
        cfg, rng = self.config, self.rng
        axis = target.position - expert.position
        if np.linalg.norm(axis) < 1e-9:  # target right at the keyframe: fall back to the gripper's approach axis
            axis = quat_xyzw_to_matrix(expert.quat_xyzw)[:, 2]
        axis = axis / np.linalg.norm(axis)
        angle = float(cfg.alignment_rotation_rad.sample(rng, 1)[0])
        quat = matrix_to_quat_xyzw(rotation_about(axis, angle) @ quat_xyzw_to_matrix(expert.quat_xyzw))
        noise = cfg.alignment_translation.sample(rng, 3)
        if rng.random() < cfg.alignment_in_plane_probability:
            noise = noise - np.dot(noise, axis) * axis
        position = expert.position + noise
        weights = np.array(cfg.alignment_mode_weights, dtype=float)
        if not cfg.rotate_alignment:
            weights[0], weights[2] = 0.0, 0.0
        mode = ("rotation", "translation", "rotation+translation")[
            int(np.searchsorted(np.cumsum(weights / weights.sum()), rng.random(), side="right"))]
        return _with(expert, position=position if "translation" in mode else expert.position,
                     quat_xyzw=quat if "rotation" in mode else expert.quat_xyzw, ignore_collision=False), mode

    def _grasp(self, expert: Waypoint, alignment: Waypoint) -> tuple[Waypoint, str]:
        cfg, rng = self.config, self.rng
        position = expert.position + cfg.grasp_interpolation.sample(rng) * (alignment.position - expert.position)
        mode = "interpolation"
        if rng.random() < cfg.grasp_plane_probability:
            axis = expert.position - alignment.position
            axis = axis / max(np.linalg.norm(axis), 1e-12)
            noise = cfg.grasp_translation.sample(rng, 3)
            position = position + noise - np.dot(noise, axis) * axis
            mode = "interpolation+plane"
        return _with(expert, position=position), mode

    def _push(self, start: Waypoint, expert: Waypoint, objects: Sequence[np.ndarray]) -> tuple[Waypoint, str]:
        """To a point past a random object, on the line from the previous keyframe over it, at the
        object's height, in the expert's orientation and gripper state. From a high keyframe the
        straight path may pass above the object: those pushes tend to be harmless and fail."""
        cfg, rng = self.config, self.rng
        target = np.asarray(objects[int(rng.integers(len(objects)))], dtype=float)
        heading = target[:2] - start.position[:2]
        if np.linalg.norm(heading) < 1e-6:  # right above it: push off in a random direction
            heading = rng.normal(size=2)
        heading = heading / np.linalg.norm(heading)
        position = target.copy()
        position[:2] += rng.uniform(*cfg.push_past_m) * heading
        position[2] = max(target[2], cfg.push_min_height_m)
        # kept inside the bounds (not redrawn): objects near the edge are the ones worth shoving off
        position = np.clip(position, cfg.bounds.lower, cfg.bounds.upper)
        return _with(expert, position=position, ignore_collision=True), "push"

    def _place(self, expert: Waypoint, alignment: Waypoint) -> tuple[Waypoint, str]:
        f = self.config.place_interpolation.sample(self.rng)
        return _with(expert, position=expert.position + f * (alignment.position - expert.position),
                     quat_xyzw=slerp(expert.quat_xyzw, alignment.quat_xyzw, f), gripper_open=False), "interpolation"
