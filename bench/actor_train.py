"""Where a training step of the actor spends its time on this machine, part by part.

    python bench/actor_train.py [--recipe training/actor_crop_hour.yaml] [--steps 30] [--threads 2]

Eight samples of the twin's pick_and_place_fruit scene (other seeds, other arm poses) at the
recipe's actor config; a step as `actor/train.py` takes it: collate, SE(3) augmentation, render +
language (`ActorInputs`), targets, forward, backward, optimizer. Medians over --steps steps
after a warm-up; the peer row is the same step at the tiny preset (no crop, no FiLM), and the
last column is each part's share of the step.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import torch

from racer_real.actor import actor_preset
from racer_real.actor.data import collate, sample_from_observation
from racer_real.actor.inputs import ActorInputs
from racer_real.actor.language import MiniLMEncoder
from racer_real.actor.losses import actor_loss
from racer_real.actor.model import MultiViewTransformer
from racer_real.actor.optim import build_optimizer
from racer_real.actor.train import augment_batch
from racer_real.training.recipe import load_recipe

HOUR_RECIPE = os.path.join(os.path.dirname(__file__), "..", "training", "actor_crop_hour.yaml")


def _samples(config, n: int):
    from racer_real.station import DrakeStation, load_scenario

    station = DrakeStation(load_scenario(), task="pick_and_place_fruit", seed=0)
    samples = []
    for seed in range(n):
        station.reset(seed=seed)
        keyframes = station.expert_keyframes()
        obs = station.observe()
        samples.append(sample_from_observation(obs, station.variation.goal, "move above the fruit",
                                               keyframes[0], config.bounds, config.voxel_m))
    return samples


def _step_parts(config, samples, encoder, steps: int) -> dict[str, float]:
    torch.manual_seed(0)
    inputs = ActorInputs(config, encoder)
    model = MultiViewTransformer(config, encoder.dim)
    t = config.train
    optimizer = build_optimizer(t.optimizer, model.parameters(), t.lr, t.weight_decay)
    times: dict[str, list[float]] = {}

    def timed(name, fn):
        t0 = time.perf_counter()
        out = fn()
        times.setdefault(name, []).append(time.perf_counter() - t0)
        return out

    model.train()
    for step in range(steps + 2):  # two warm-up steps (the language cache fills, allocators settle)
        gen = torch.Generator().manual_seed(step)
        batch = timed("collate", lambda: collate(samples, config.max_points, gen))
        batch = timed("SE(3) augmentation", lambda: augment_batch(batch, inputs, config, gen))
        x = timed("render views + proprio + language", lambda: inputs.model_inputs(batch))
        targets = timed("targets (heatmaps, bins)", lambda: inputs.targets(batch))
        outputs = timed("forward", lambda: model(**x, focus=targets["heatmap"]))
        loss = timed("loss", lambda: actor_loss(outputs, targets)[0])
        optimizer.zero_grad(set_to_none=True)
        timed("backward", loss.backward)
        timed("optimizer (+ grad clip)", lambda: (torch.nn.utils.clip_grad_norm_(model.parameters(), t.grad_clip_norm),
                                                  optimizer.step()))
    return {name: float(np.median(v[2:])) * 1e3 for name, v in times.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--recipe", default=HOUR_RECIPE, help="the recipe whose actor config is timed")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--threads", type=int, default=2, help="torch threads (the hour recipes use 2)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)

    config = load_recipe(args.recipe).actor()
    samples = _samples(config, config.train.batch_size)
    encoder = MiniLMEncoder()
    runs = {os.path.basename(args.recipe): _step_parts(config, samples, encoder, args.steps),
            "tiny preset (peer)": _step_parts(actor_preset("tiny"), samples, encoder, args.steps)}
    print(f"machine: {platform.machine()} {platform.processor() or platform.platform()}, {os.cpu_count()} CPUs, "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads; batch {len(samples)}, clouds "
          f"{min(len(s.points) for s in samples)}-{max(len(s.points) for s in samples)} points")
    for name, parts in runs.items():
        total = sum(parts.values())
        print(f"\n{name}: {total:.0f} ms per step (median parts summed), {1e3 / total:.2f} steps/s")
        print(f"{'part':40s} {'median ms':>10s} {'share':>7s}")
        for part, ms in parts.items():
            print(f"{part:40s} {ms:10.1f} {100 * ms / total:6.1f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
