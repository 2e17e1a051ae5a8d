"""Actor checkpoints: a folder with `model.safetensors` (weights, exact), `config.yaml` (the
ActorConfig) and, while training, `train_state.pt` (optimizer, schedule, step) for resuming.
A two-stage actor keeps each second stage's checkpoint, of the same form, in a folder named by its
config key (`stage_two/`, `stage_two_closed/`).

Each file is written atomically; the step is recorded in both the weights' metadata and the
train state, and a mismatch (a crash between the two writes) is refused on resume.
"""

from __future__ import annotations

from pathlib import Path

import torch
import yaml
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

from racer_real.actor.config import ActorConfig
from racer_real.actor.model import MultiViewTransformer
from racer_real.config import atomic_write_bytes, atomic_write_text, load_dataclass, to_plain
from racer_real.errors import ConfigError

WEIGHTS, CONFIG, TRAIN_STATE = "model.safetensors", "config.yaml", "train_state.pt"


def save_config(directory: str | Path, config: ActorConfig) -> None:
    atomic_write_text(Path(directory) / CONFIG, yaml.safe_dump(to_plain(config), sort_keys=False))


def load_config(directory: str | Path) -> ActorConfig:
    path = Path(directory) / CONFIG
    return load_dataclass(ActorConfig, yaml.safe_load(path.read_text()), where=str(path))


def save_checkpoint(directory: str | Path, model: MultiViewTransformer, config: ActorConfig, step: int,
                    train_state: dict | None = None) -> Path:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    save_config(directory, config)
    tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    meta = {"step": str(step), "language_dim": str(model.language.in_features)}
    atomic_write_bytes(directory / WEIGHTS, st_save(tensors, metadata=meta))
    if train_state is not None:
        import io

        buf = io.BytesIO()
        torch.save({**train_state, "step": step}, buf)
        atomic_write_bytes(directory / TRAIN_STATE, buf.getvalue())
    return directory


def load_checkpoint(directory: str | Path, device: str | torch.device = "cpu"):
    """-> (config, model in eval mode, step). Raises ConfigError naming what is missing."""
    directory = Path(directory)
    for name in (WEIGHTS, CONFIG):
        if not (directory / name).is_file():
            raise ConfigError(f"{directory} is not an actor checkpoint: {name} is missing "
                              "(train one with racer_real.actor.train_actor)")
    config = load_config(directory)
    raw = (directory / WEIGHTS).read_bytes()
    from safetensors import safe_open  # metadata only; the tensors come from the same bytes below

    with safe_open(str(directory / WEIGHTS), framework="pt") as f:
        meta = f.metadata() or {}
    model = MultiViewTransformer(config, int(meta["language_dim"]))
    model.load_state_dict(st_load(raw), strict=True)
    return config, model.to(device).eval(), int(meta.get("step", 0))


def load_train_state(directory: str | Path) -> dict | None:
    path = Path(directory) / TRAIN_STATE
    if not path.is_file():
        return None
    return torch.load(path, map_location="cpu", weights_only=True)
