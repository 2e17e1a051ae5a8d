"""The one config of `augment`: perturbation sampling, rollout filtering and catastrophe detection."""

from __future__ import annotations

import dataclasses
from typing import Any

from racer_real.augmentation.catastrophic import CatastrophicConfig
from racer_real.config import deep_merge, load_dataclass, to_plain
from racer_real.errors import ConfigError, closest_names
from racer_real.perturbation import PerturbationConfig


@dataclasses.dataclass(frozen=True, kw_only=True)
class AugmentConfig:
    """Defaults are the public RACER code's (20 candidates tried, 5 kept per crucial keyframe,
    mistakes within 1 cm and 5 degrees of the expert dropped); all of it per task via
    `task_overrides` (task -> changed fields, nested mappings merge), e.g.
    `{"push_buttons": {"perturbation": {"rotate_alignment": False}}}`."""

    perturbation: PerturbationConfig = PerturbationConfig()  # sampling, N tried / M kept, 1 cm / 5 deg drop
    catastrophic: CatastrophicConfig = CatastrophicConfig()
    keep_catastrophic_per_keyframe: int = 1  # catastrophic rollouts stored per crucial keyframe (0: none)
    replay_tolerance_m: float = 0.005  # the replayed expert prefix must reach the recorded poses this closely
    task_overrides: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.keep_catastrophic_per_keyframe < 0:
            raise ConfigError(f"keep_catastrophic_per_keyframe must be >= 0, got {self.keep_catastrophic_per_keyframe}")
        if not self.replay_tolerance_m > 0:
            raise ConfigError(f"replay_tolerance_m must be positive, got {self.replay_tolerance_m}")
        object.__setattr__(self, "task_overrides", {k: dict(v) for k, v in self.task_overrides.items()})
        for task in self.task_overrides:
            self.for_task(task)  # fail now, naming the task, rather than mid-run

    def for_task(self, task: str) -> "AugmentConfig":
        """This config with the task's overrides applied (the perturbation's own overrides too)."""
        override = self.task_overrides.get(task, {})
        fields = [f.name for f in dataclasses.fields(self) if f.name != "task_overrides"]
        for key in override:
            if key not in fields:
                raise ConfigError(f"task_overrides.{task}: unknown key {key!r}; {closest_names(key, fields)}")
        config = self
        if override:
            base = to_plain(dataclasses.replace(self, task_overrides={}))
            config = load_dataclass(AugmentConfig, deep_merge(base, override), where=f"task_overrides.{task}")
        return dataclasses.replace(config, perturbation=config.perturbation.for_task(task), task_overrides={})

    def with_counts(self, candidates: int | None = None, keep: int | None = None) -> "AugmentConfig":
        """The command line's --candidates / --keep on top of the file's values."""
        changes = {k: v for k, v in (("candidates_per_keyframe", candidates), ("keep_per_keyframe", keep))
                   if v is not None}
        if not changes:
            return self
        p = self.perturbation
        if "keep_per_keyframe" in changes and "candidates_per_keyframe" not in changes:
            changes["candidates_per_keyframe"] = max(p.candidates_per_keyframe, changes["keep_per_keyframe"])
        return dataclasses.replace(self, perturbation=dataclasses.replace(p, **changes))
