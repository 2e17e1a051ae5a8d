"""The RACER checkpoint folder that `train` and `finetune` write and `serve` loads:

    DIR/actor/          the actor's checkpoint (model.safetensors + config.yaml; train_state.pt while training)
    DIR/supervisor/     the supervisor (save_pretrained + supervisor.yaml); absent for actor-only recipes
    DIR/backend.yaml    kind: racer, so `python -m racer_real.serve --checkpoint DIR` hosts it
    DIR/recipe.yaml     the recipe as run (with the configs it resolved)
    DIR/model_card.md   + model_card.json: data, configs, metrics, wall times, git commit, machine
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import subprocess
from pathlib import Path

import torch
import yaml

from racer_real.config import atomic_write_text, to_plain
from racer_real.errors import ConfigError

ACTOR_DIR, SUPERVISOR_DIR = "actor", "supervisor"
BACKEND_FILE, RECIPE_FILE, CARD_JSON, CARD_MD = "backend.yaml", "recipe.yaml", "model_card.json", "model_card.md"


@dataclasses.dataclass(frozen=True)
class RacerCheckpoint:
    root: Path

    def __init__(self, root: str | Path):
        object.__setattr__(self, "root", Path(root))

    @property
    def actor_dir(self) -> Path:
        return self.root / ACTOR_DIR

    @property
    def supervisor_dir(self) -> Path:
        return self.root / SUPERVISOR_DIR

    @property
    def has_supervisor(self) -> bool:
        from racer_real.supervisor.train import CONFIG_FILE

        return (self.supervisor_dir / CONFIG_FILE).is_file()

    def check(self) -> "RacerCheckpoint":
        """Raise ConfigError unless the folder holds at least a finished actor."""
        from racer_real.actor.checkpoint import CONFIG, WEIGHTS

        if not all((self.actor_dir / f).is_file() for f in (WEIGHTS, CONFIG)):
            raise ConfigError(f"{self.root} is not a RACER checkpoint: {self.actor_dir} holds no actor; "
                              "make one with `python -m racer_real.train STORE --out DIR`")
        return self

    def card(self) -> dict:
        path = self.root / CARD_JSON
        return json.loads(path.read_text()) if path.is_file() else {}

    def serving_settings(self) -> dict:
        """What backend.yaml sets beyond which folders to serve (device, test-time augmentation, help
        bias...): a person's choices, kept when the folder's backend.yaml is written again."""
        path = self.root / BACKEND_FILE
        data = yaml.safe_load(path.read_text()) if path.is_file() else None
        return {k: v for k, v in (data or {}).items() if k not in ("kind", "actor", "supervisor")}

    def write_backend(self, least_turn: bool = False, settings: dict | None = None) -> None:
        """`least_turn`: the actor learnt the experts' half-turn labels (train.canonical_half_turn),
        which can sit half a turn from the arm's orientation: serve the nearer of the pair.
        `settings` (`serving_settings` of this or another folder) override these defaults."""
        data = {"kind": "racer", "actor": ACTOR_DIR, "supervisor": SUPERVISOR_DIR if self.has_supervisor else "",
                "device": "auto", "actor_least_turn": least_turn, **(settings or {})}
        atomic_write_text(self.root / BACKEND_FILE, "# Serve with: python -m racer_real.serve --checkpoint "
                          f"{self.root}\n" + yaml.safe_dump(data, sort_keys=False))

    def write_recipe(self, recipe) -> None:
        atomic_write_text(self.root / RECIPE_FILE, yaml.safe_dump(to_plain(recipe), sort_keys=False))

    def write_card(self, card: dict) -> None:
        card = {**card, "provenance": provenance()}
        atomic_write_text(self.root / CARD_JSON, json.dumps(card, indent=2, default=str))
        atomic_write_text(self.root / CARD_MD, card_markdown(card))


def provenance() -> dict:
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10,
                                cwd=Path(__file__).resolve().parent).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True, timeout=10,
                                    cwd=Path(__file__).resolve().parent).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", False
    return {"git_commit": commit or "unknown (not a git checkout, or no commit yet)", "git_dirty": dirty,
            "torch": torch.__version__, "python": platform.python_version(), "platform": platform.platform(),
            "cpu_count": os.cpu_count(), "cuda": torch.cuda.get_device_name(0)
            if torch.cuda.is_available() else "none"}


def card_markdown(card: dict) -> str:
    """A short human-readable card; the JSON beside it holds everything."""
    lines = [f"# RACER checkpoint: {card.get('recipe', {}).get('name', '?')} ({card.get('mode', '?')})", ""]
    data = card.get("data", {})
    lines += ["## Data", "", f"- store: `{data.get('store', '?')}`",
              f"- episodes: {data.get('train_episodes', 0)} train, {data.get('validation_episodes', 0)} validation",
              f"- by task (train): {data.get('train_by_task', {})}",
              f"- actor samples: {data.get('actor_train_samples', 0)} train, "
              f"{data.get('actor_validation_samples', 0)} validation; supervisor samples: "
              f"{data.get('supervisor_train_samples', 0)}", ""]
    if card.get("from_sim"):
        lines += [f"Fine-tuned from `{card['from_sim']}`.", ""]
    lines += ["## Metrics", "", "| stage | metric | value |", "|---|---|---|"]
    for stage, metrics in card.get("metrics", {}).items():
        for k, v in metrics.items():
            if not isinstance(v, (list, dict)):
                lines.append(f"| {stage} | {k} | {v:.4g} |" if isinstance(v, float) else f"| {stage} | {k} | {v} |")
    lines += ["", "## Wall time", ""]
    lines += [f"- {stage}: {s:.1f} s" for stage, s in card.get("wall_time_s", {}).items()]
    prov = card.get("provenance", {})
    lines += ["", "## Provenance", "", f"- git commit: {prov.get('git_commit')} (dirty: {prov.get('git_dirty')})",
              f"- torch {prov.get('torch')}, {prov.get('platform')}, {prov.get('cpu_count')} CPUs, "
              f"GPU: {prov.get('cuda')}", "", "Configs: `recipe.yaml`, `actor/config.yaml`, "
              "`supervisor/supervisor.yaml`; full card: `model_card.json`.", ""]
    return "\n".join(lines)
