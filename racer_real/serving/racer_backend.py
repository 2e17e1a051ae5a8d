"""`RacerBackend`: a trained RACER checkpoint (supervisor + actor) behind the policy server.

Per step: the supervisor looks at the front image, the goal, the previous instruction and how the
arm moved since the session's last step, and writes the instruction (or asks for help); an
operator's instruction overrides it (RACER+H); the actor predicts the waypoint for that
instruction. Without a supervisor (actor-only recipes, the RVT baseline) the goal stands in for
the instruction, as it did in training (`instruction_field: none`).

``backend.yaml`` (written by `python -m racer_real.train` / `finetune`)::

    kind: racer
    actor: actor            # folders relative to the checkpoint folder
    supervisor: supervisor  # "" for an actor-only checkpoint
    device: auto            # auto = cuda when available
    actor_augmentations: 1  # > 1: test-time augmentation of the actor (ActorPolicy), that many passes
    actor_least_turn: true  # each rotation or its half turn, whichever turns the wrist less (train writes
                            # true for actors trained on half-turn labels; absent: false, the plain answer)
    actor_stage_two_answers: pose   # what a two-stage actor's stage two answers: pose (RVT-2),
                                    # position or rotation (the other stays stage one's)
    actor_stage_two_max_shift_m: 0  # > 0: stage two's position only within this of stage one's per axis
    actor_stage_two_augmentations: 1  # > 1: test-time augmentation of stage two's crops too
    supervisor_help_bias: 0  # > 0: logits added to the supervisor's call for help (Supervisor's help_bias)
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from pathlib import Path

import numpy as np

from racer_real.actor.config import STAGE_TWO_ANSWERS
from racer_real.config import load_dataclass, to_plain
from racer_real.contracts import Waypoint
from racer_real.errors import ConfigError
from racer_real.serving.backend import BACKEND_FILE, PolicyBackend
from racer_real.serving.protocol import ACTION_CONVENTION, StepReply, StepRequest

logger = logging.getLogger(__name__)
BACKEND_KIND = "racer"
_MAX_SESSIONS = 64  # previous observations kept for the state description; oldest sessions dropped first


@dataclasses.dataclass(frozen=True, kw_only=True)
class RacerBackendConfig:
    kind: str = BACKEND_KIND
    actor: str = "actor"
    supervisor: str = "supervisor"
    device: str = "auto"
    camera_width_px: int = 848  # what the server accepts (the D455's depth mode)
    camera_height_px: int = 480
    actor_augmentations: int = 1  # ActorPolicy's test-time augmentation: 1 = the plain answer only
    actor_least_turn: bool = False  # ActorPolicy's least_turn: the half turn nearer the arm's orientation
    actor_stage_two_answers: str = "pose"  # ActorPolicy's stage_two_answers: pose, position or rotation
    actor_stage_two_max_shift_m: float = 0.0  # ActorPolicy's stage_two_max_shift_m: 0 = no limit
    actor_stage_two_augmentations: int = 1  # ActorPolicy's stage_two_augmentations: 1 = none
    supervisor_help_bias: float = 0.0  # Supervisor's help_bias: 0 = its plain greedy reply

    def __post_init__(self):
        for key in ("actor_augmentations", "actor_stage_two_augmentations"):
            if getattr(self, key) < 1:
                raise ConfigError(f"{key} must be >= 1 (1 = none), got {getattr(self, key)}")
        if self.actor_stage_two_answers not in STAGE_TWO_ANSWERS:
            raise ConfigError(f"actor_stage_two_answers must be one of {STAGE_TWO_ANSWERS}, "
                              f"got {self.actor_stage_two_answers!r}")
        if self.actor_stage_two_max_shift_m < 0:
            raise ConfigError(f"actor_stage_two_max_shift_m must be >= 0 (0 = no limit), "
                              f"got {self.actor_stage_two_max_shift_m}")
        if not math.isfinite(self.supervisor_help_bias):
            raise ConfigError(f"supervisor_help_bias must be a finite number of logits, "
                              f"got {self.supervisor_help_bias}")
        if self.kind != BACKEND_KIND:
            raise ConfigError(f"RacerBackendConfig needs kind {BACKEND_KIND!r}, got {self.kind!r}")
        if not self.actor:
            raise ConfigError("backend.yaml of kind racer needs `actor:` (the actor's folder)")


class RacerBackend(PolicyBackend):
    """Supervisor (optional) + actor, both injected; `from_checkpoint` builds them from a folder."""

    def __init__(self, actor, supervisor=None, config: RacerBackendConfig = RacerBackendConfig(),
                 model_ids: dict[str, str] | None = None):
        self.actor = actor
        self.supervisor = supervisor
        self.config = config
        self.model_ids = {"backend": BACKEND_KIND, "actor": "actor", "supervisor": "none" if supervisor is None
                          else "supervisor", **(model_ids or {})}
        # session -> its previous end-effector state and (for a supervisor that reads it) front image
        self._last: dict[str, tuple[Waypoint, np.ndarray | None]] = {}
        self._keep_rgb = supervisor is not None and supervisor.model.reads_frame_before

    @classmethod
    def from_checkpoint(cls, checkpoint_dir: str | Path, config: RacerBackendConfig = RacerBackendConfig()):
        import torch

        from racer_real.actor import ActorPolicy
        from racer_real.supervisor import Supervisor

        root = Path(checkpoint_dir)
        device = config.device if config.device != "auto" else ("cuda" if torch.cuda.is_available() else "cpu")
        actor = ActorPolicy.from_checkpoint(root / config.actor, device=device,
                                            augmentations=config.actor_augmentations,
                                            least_turn=config.actor_least_turn,
                                            stage_two_answers=config.actor_stage_two_answers,
                                            stage_two_max_shift_m=config.actor_stage_two_max_shift_m,
                                            stage_two_augmentations=config.actor_stage_two_augmentations)
        supervisor = None
        if config.supervisor:
            supervisor = Supervisor.from_pretrained(root / config.supervisor, help_bias=config.supervisor_help_bias)
            supervisor.model.model.to(device)
        card = {}
        if (root / "model_card.json").is_file():
            import json

            card = json.loads((root / "model_card.json").read_text())
        ids = {"actor": f"{root.name}/{config.actor}:{actor.config.name}",
               "supervisor": f"{root.name}/{config.supervisor}" if supervisor else "none",
               "mode": card.get("mode", "unknown")}
        return cls(actor, supervisor, config, ids)

    def handshake_info(self) -> dict:
        bounds = self.actor.config.bounds
        return {"model_ids": dict(self.model_ids), "config": to_plain(self.config),
                "camera": {"width_px": self.config.camera_width_px, "height_px": self.config.camera_height_px},
                "scene_bounds": {"lower": list(bounds.lower), "upper": list(bounds.upper)},
                "action_convention": dict(ACTION_CONVENTION)}

    def step(self, request: StepRequest) -> StepReply:
        from racer_real.language.heuristic import as_waypoint, robot_state_description

        t0 = time.perf_counter()
        obs = request.observation
        first = not request.prev_instruction
        previous, previous_rgb = (None, None) if first else self._last.get(request.session, (None, None))
        self._remember(request.session, as_waypoint(obs), obs.rgb if self._keep_rgb else None)
        timings = {}
        if request.operator_instruction:
            instruction, assessment = request.operator_instruction, "operator instruction (supervisor not asked)"
        elif self.supervisor is not None:
            # Without the previous observation (a new server, a lost session) the state is described as unknown.
            description = "" if first else robot_state_description(previous, obs)
            out = self.supervisor.next_instruction(obs.rgb, request.goal, None if first else request.prev_instruction,
                                                   description, previous_rgb)
            timings["supervisor_ms"] = (time.perf_counter() - t0) * 1e3
            if out.ask_for_help:
                return StepReply(assessment=out.analysis or out.raw, instruction=out.next_instruction,
                                 ask_for_help=True, waypoint=None, timings_ms=timings)
            # A reply without an instruction (malformed) falls back to the goal rather than stopping the arm.
            instruction, assessment = out.next_instruction or request.goal, out.analysis or out.raw
        else:
            instruction, assessment = request.goal, "no supervisor: the goal is the instruction"
        t1 = time.perf_counter()
        waypoint = self.actor.predict(obs, request.goal, instruction)
        timings.update(actor_ms=(time.perf_counter() - t1) * 1e3, backend_ms=(time.perf_counter() - t0) * 1e3)
        return StepReply(assessment=assessment, instruction=instruction, ask_for_help=False, waypoint=waypoint,
                         timings_ms=timings)

    def _remember(self, session: str, state: Waypoint, rgb: np.ndarray | None) -> None:
        self._last.pop(session, None)
        self._last[session] = (state, rgb)
        while len(self._last) > _MAX_SESSIONS:
            self._last.pop(next(iter(self._last)))


def load_racer_backend(checkpoint_dir: Path, data: dict) -> PolicyBackend:
    config = load_dataclass(RacerBackendConfig, data, where=f"{Path(checkpoint_dir) / BACKEND_FILE}")
    return RacerBackend.from_checkpoint(checkpoint_dir, config)
