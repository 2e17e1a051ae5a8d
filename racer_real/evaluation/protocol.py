"""Which episodes an evaluation runs: the paper's protocol (per task 7 regular + 3 goal change of 10),
seeded so that every model variant sees the very same episodes."""

from __future__ import annotations

import dataclasses

from racer_real.errors import ConfigError

SEED_STRIDE = 10_000  # episode seeds of seed group s: s * SEED_STRIDE + k, far from training seeds


@dataclasses.dataclass(frozen=True, kw_only=True)
class EvalConfig:
    tasks: tuple[str, ...]
    episodes: int = 10  # per task and seed group (the paper: 10)
    goal_change_fraction: float = 0.3  # the last 30% of each task's episodes switch goal (paper: 3 of 10)
    seed_groups: tuple[int, ...] = (0,)  # mean +/- std is taken over these
    max_steps: int = 20  # motions per episode
    domain: str = "sim"  # "sim" (clean twin), "real" (the twin's shifted real domain) or one half of it
    protocol: str = "regular"  # "regular" (goal change included) or "unseen" (held-out tasks)
    instructions: str = "supervisor"  # supervisor | oracle (the expert's rich instruction) | human (RACER+H)
    # The instructor counts an expert keyframe as reached within this distance / angle (same gripper state).
    reach_tolerance: tuple[float, float] = (0.02, 6.0)
    wording_seed: int = 0  # seeds the oracle's / human's phrasing (the scenes are seeded by seed_groups)

    def __post_init__(self):
        if self.episodes < 1 or self.max_steps < 1:
            raise ConfigError("--episodes and --max-steps must be at least 1")
        if not 0.0 <= self.goal_change_fraction <= 1.0:
            raise ConfigError(f"--goal-change-fraction must lie in [0, 1], got {self.goal_change_fraction}")
        from racer_real.station.domain import DOMAIN_NAMES  # here: the station package imports Drake

        if self.domain not in DOMAIN_NAMES:
            raise ConfigError(f"--domain must be one of {', '.join(DOMAIN_NAMES)}, got {self.domain!r}")
        if self.instructions not in ("supervisor", "oracle", "human"):
            raise ConfigError(f"--instructions must be supervisor, oracle or human, got {self.instructions!r}")
        if not (self.reach_tolerance[0] > 0 and self.reach_tolerance[1] > 0):
            raise ConfigError(f"--reach-tolerance needs a positive distance and angle, got {self.reach_tolerance}")
        if not self.seed_groups:
            raise ConfigError("--seeds needs at least one seed group")


@dataclasses.dataclass(frozen=True, kw_only=True)
class EpisodeSpec:
    variant: str  # label of the model variant (e.g. "RACER")
    task: str
    seed_group: int
    index: int  # episode index within (task, seed group)
    seed: int
    goal_change: bool
    domain: str
    max_steps: int
    instructions: str = "supervisor"
    reach_tolerance: tuple[float, float] = (0.02, 6.0)
    wording_seed: int = 0

    @property
    def key(self) -> str:
        return f"{self.variant}|{self.scene_key}"

    @property
    def scene_key(self) -> str:
        """The episode without the variant: every variant of an evaluation meets the same scene and,
        from the oracle or the human, the same wording (seeded by this, not by `key`)."""
        source = "" if self.instructions == "supervisor" else f"|{self.instructions}"
        if self.instructions != "supervisor" and tuple(self.reach_tolerance) != (0.02, 6.0):
            source += f"@{self.reach_tolerance[0]:g}m{self.reach_tolerance[1]:g}deg"
        if self.instructions != "supervisor" and self.wording_seed:
            source += f"~w{self.wording_seed}"
        return f"{self.domain}{source}|{self.task}|{self.seed_group}|{self.index}"


def plan_episodes(config: EvalConfig, variants: list[str]) -> list[EpisodeSpec]:
    """Every (variant, task, seed group, episode) of the evaluation, in a stable order."""
    n_change = round(config.episodes * config.goal_change_fraction) if config.protocol == "regular" else 0
    specs = []
    for variant in variants:
        for task in config.tasks:
            for group in config.seed_groups:
                for k in range(config.episodes):
                    specs.append(EpisodeSpec(variant=variant, task=task, seed_group=group, index=k,
                                             seed=group * SEED_STRIDE + k, goal_change=k >= config.episodes - n_change,
                                             domain=config.domain, max_steps=config.max_steps,
                                             instructions=config.instructions,
                                             reach_tolerance=tuple(config.reach_tolerance),
                                             wording_seed=config.wording_seed))
    return specs
