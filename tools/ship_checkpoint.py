"""Copy a finished RACER checkpoint into the small form shipped in checkpoints/ (<= 20 MB).

    python tools/ship_checkpoint.py runs/racer_sim checkpoints/racer_sim_tiny

Keeps the weights, configs, tokenizer and model card; drops optimizer states and intermediate
checkpoints (training resumes from the original folder, not from the shipped one). The
supervisor's weights are stored in float16 (it is loaded in its config's float32, so this costs
only float16 rounding of the weights) because float32 would put the folder just over 20 MB.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

DROP = ("train_state.pt", "trainer_state.pt")


def ship(src: Path, dst: Path) -> None:
    if not (src / "backend.yaml").is_file():
        sys.exit(f"error: {src} is not a finished checkpoint (no backend.yaml)")
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src, tmp, ignore=shutil.ignore_patterns(*DROP, "checkpoint-*"))
    weights = tmp / "supervisor" / "model.safetensors"
    if weights.is_file():
        tensors = load_file(weights)
        save_file({k: v.to(torch.float16) if v.is_floating_point() else v for k, v in tensors.items()}, weights,
                  metadata={"format": "pt"})
    shutil.rmtree(dst, ignore_errors=True)
    tmp.rename(dst)
    size = sum(f.stat().st_size for f in dst.rglob("*") if f.is_file())
    print(f"shipped {src} -> {dst}: {size / 1e6:.1f} MB")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    ship(Path(sys.argv[1]), Path(sys.argv[2]))
