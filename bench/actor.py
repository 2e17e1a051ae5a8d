"""Actor inference latency on this machine, and parameter counts of the tiny and paper configs.

    python bench/actor.py [--repeats 30] [--no-station]

One observation comes from the Drake twin (848x480 RGB-D, pick_and_place_fruit) unless --no-station.
Rows: the end-to-end `ActorPolicy.predict` for the tiny config (untrained weights: latency does not
depend on them), its parts (perception, render + proprio, language from the cache, network, decode),
batched prediction for 4 robots, test-time augmentation (8 passes), the two-stage (coarse-to-fine)
tiny actor end to end, and one forward pass of the paper-size config as the peer.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import torch

from racer_real.actor import ActorPolicy, actor_preset
from racer_real.actor.data import collate, sample_from_observation
from racer_real.actor.language import MiniLMEncoder
from racer_real.actor.model import MultiViewTransformer, count_parameters
from racer_real.training.recipe import load_recipe

TWO_STAGE_RECIPE = os.path.join(os.path.dirname(__file__), "..", "training", "actor_two_stage_hour.yaml")


def _observation(use_station: bool):
    if use_station:
        from racer_real.station import DrakeStation, load_scenario

        return DrakeStation(load_scenario(), task="pick_and_place_fruit", seed=0).observe()
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "actor"))
    from actor_synth import synthetic_observation

    return synthetic_observation((0.6, 0.1), (0.4, -0.2), size=(848, 480))


def _time(fn, repeats: int) -> tuple[float, float]:
    fn()  # warm-up
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return float(np.median(t)) * 1e3, float(np.percentile(t, 90)) * 1e3


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--no-station", action="store_true", help="a synthetic 848x480 observation instead of the twin")
    args = parser.parse_args(argv)

    obs = _observation(not args.no_station)
    encoder = MiniLMEncoder()
    tiny, paper = actor_preset("tiny"), actor_preset("paper")
    torch.manual_seed(0)
    policy = ActorPolicy(tiny, MultiViewTransformer(tiny, encoder.dim), encoder)
    goal, instruction = "put the apple in the bowl", "move the gripper above the red apple"
    c = tiny
    sample = sample_from_observation(obs, goal, instruction, policy.predict(obs, goal, instruction), c.bounds, c.voxel_m)
    batch = collate([sample], c.max_points, torch.Generator().manual_seed(0), with_targets=False)
    inputs = policy.inputs.model_inputs(batch)

    rows = []
    with torch.inference_mode():
        rows.append(("tiny: predict(observation) end to end", *_time(lambda: policy.predict(obs, goal, instruction), args.repeats)))
        rows.append(("  perception (crop + voxel + outliers)",
                     *_time(lambda: sample_from_observation(obs, goal, instruction, sample.target, c.bounds, c.voxel_m), args.repeats)))
        rows.append(("  render views + proprio + cached language", *_time(lambda: policy.inputs.model_inputs(batch), args.repeats)))
        rows.append(("  network forward", *_time(lambda: policy.model(**inputs), args.repeats)))
        out = policy.model(**inputs)
        rows.append(("  decode to Waypoint", *_time(lambda: policy.inputs.waypoints(out), args.repeats)))
        med, p90 = _time(lambda: policy.predict_batch([obs] * 4, [goal] * 4, [instruction] * 4), max(3, args.repeats // 3))
        rows.append(("tiny: predict_batch(4 observations), per observation", med / 4, p90 / 4))
        augmented = ActorPolicy(tiny, policy.model, encoder, augmentations=8)
        rows.append(("tiny + test-time augmentation (8 passes in one batch)",
                     *_time(lambda: augmented.predict(obs, goal, instruction), args.repeats)))
        two = load_recipe(TWO_STAGE_RECIPE).actor()
        two_stage = ActorPolicy(two, MultiViewTransformer(two, encoder.dim), encoder,
                                stage_two=MultiViewTransformer(two.stage_two, encoder.dim))
        rows.append(("tiny two-stage (actor_two_stage_hour): predict end to end",
                     *_time(lambda: two_stage.predict(obs, goal, instruction), args.repeats)))
        paper_model = MultiViewTransformer(paper, encoder.dim).eval()
        V, S = len(paper.views), paper.image_size_px
        x = dict(images=torch.rand(1, V, 7, S, S), proprio=torch.rand(1, 9), lang=inputs["lang"], lang_mask=inputs["lang_mask"])
        med, p90 = _time(lambda: paper_model(**x), 2)
        rows.append(("paper: network forward (peer, 3 runs)", med, p90))

    print(f"machine: {platform.machine()} {platform.processor() or platform.platform()}, "
          f"{os.cpu_count()} CPUs, torch {torch.__version__}, {torch.get_num_threads()} threads; "
          f"observation {obs.depth_m.shape[1]}x{obs.depth_m.shape[0]}, cloud {len(sample.points)} points")
    print(f"{'what':58s} {'median ms':>10s} {'p90 ms':>10s}")
    for name, med, p90 in rows:
        print(f"{name:58s} {med:10.1f} {p90:10.1f}")
    print(f"\n{'config':10s} {'parameters':>12s}  (language encoder frozen, not counted: MiniLM 22.7M)")
    for name, cfg in (("tiny", tiny), ("paper", paper)):
        print(f"{name:10s} {count_parameters(MultiViewTransformer(cfg, encoder.dim)):12,d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
