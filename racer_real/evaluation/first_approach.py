"""`python -m racer_real.evaluation.first_approach CHECKPOINT`: a two-stage actor's first approach, per goal object.

    python -m racer_real.evaluation.first_approach runs/ft_dagger3 --task pick_and_place_fruit --domain real \\
        --seed 100 --episodes 100 --json out/first_approach.json

A closed-loop episode that stops at its first keyframe says only that it stopped. This resets the
twin to each seed, asks the served actor (test-time augmentation as backend.yaml sets it) for its
first waypoint from home with the oracle's first instruction, once with stage one alone and once
refined by stage two, and tables per goal object the median position and grasp-yaw errors against
the expert's first keyframe and how many land within the evaluation's reach tolerance;
`--wordings N` asks each seed in N of the oracle's wordings and tables how far the words alone move
each stage's answer. The seeds
run from --seed (default 100): keep them away from the evaluation's (seed group 0 is seeds 0-19).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses

import numpy as np

from racer_real.cli import add_common_args, progress_bar, run_command, scenario_from_args
from racer_real.dataset.schema import grasp_angle_deg
from racer_real.errors import ConfigError


def first_approaches(checkpoint_dir, scenario, task: str, seeds: range, progress: bool = True,
                     wordings: int = 1) -> list[dict]:
    """One record per seed: the goal object and each stage's distance (m) and grasp angle (deg) from
    the expert's first keyframe, told in the oracle's wording 0. With `wordings` > 1 the same
    instruction in that many wordings (the oracle's seeds 0, 1, ...), and each stage's `spread_m`:
    the answers' mean distance from their mean, what the words alone move them."""
    from racer_real.actor import ActorPolicy
    from racer_real.evaluation.instructor import ExpertInstructor
    from racer_real.runtime.environment import SimEnvironment
    from racer_real.serving.backend import load_backend
    from racer_real.station import DrakeStation

    refined_policy = getattr(load_backend(checkpoint_dir), "actor", None)
    if getattr(refined_policy, "stage_two", None) is None:
        raise ConfigError(f"{checkpoint_dir} serves no two-stage actor: this compares its two stages")
    p = refined_policy  # stage one alone: the same model and serving options, no second stage
    stage_one = dataclasses.replace(p.config, stage_two=None, stage_two_closed=None)
    stage_one_policy = ActorPolicy(stage_one, p.model, p.inputs.language, p.device, augmentations=p.augmentations,
                                   least_turn=p.least_turn)
    station = DrakeStation(scenario, task=task, seed=0)
    instructors = [ExpertInstructor("oracle", seed=w) for w in range(wordings)]
    records = []
    for seed in progress_bar(seeds, desc="first approaches", disable=not progress):
        station.reset(seed=seed)
        env = SimEnvironment(station, episode_id=f"first-approach-{seed}")
        observation, goal = env.observe(), env.goal
        texts = []
        for instructor in instructors:
            instructor.start(env)
            texts.append(instructor.before_step(observation, goal))
        keyframe = station.expert_keyframes()[0]
        record = {"seed": seed, "goal": goal, "object": str(station.variation.target[0])}
        for stage, policy in (("stage_one", stage_one_policy), ("stage_two", refined_policy)):
            answers = [policy.predict(observation, goal, text) for text in texts]
            w = answers[0]
            record[stage] = {"translation_m": float(np.linalg.norm(w.position - keyframe.position)),
                             "rotation_deg": float(grasp_angle_deg(w.quat_xyzw, keyframe.quat_xyzw))}
            if wordings > 1:
                positions = np.array([a.position for a in answers])
                record[stage]["spread_m"] = float(np.linalg.norm(positions - positions.mean(0), axis=1).mean())
        records.append(record)
    for instructor in instructors:
        instructor.close()
    return records


def summarize(records: list[dict], reach_tolerance: tuple[float, float]) -> list[dict]:
    """Per goal object: seeds, and per stage the median errors and how many reached."""
    metres, degrees = reach_tolerance
    by_object = collections.defaultdict(list)
    for r in records:
        by_object[r["object"]].append(r)
    rows = []
    for name, group in sorted(by_object.items()):
        row = {"object": name, "n": len(group)}
        for stage in ("stage_one", "stage_two"):
            m = np.array([r[stage]["translation_m"] for r in group])
            d = np.array([r[stage]["rotation_deg"] for r in group])
            row[stage] = {"median_translation_m": float(np.median(m)), "median_rotation_deg": float(np.median(d)),
                          "reached": int(((m <= metres) & (d <= degrees)).sum())}
            if "spread_m" in group[0][stage]:
                row[stage]["median_spread_m"] = float(np.median([r[stage]["spread_m"] for r in group]))
        rows.append(row)
    return rows


def format_table(rows: list[dict]) -> str:
    spread = bool(rows) and "median_spread_m" in rows[0]["stage_one"]
    extra = " | stage one / with stage two: cm moved by the wording (median)" if spread else ""
    lines = ["| goal object | seeds | stage one: cm / deg (median), reached "
             f"| with stage two: cm / deg (median), reached{extra} |", "|---|---|---|---|" + ("---|" if spread else "")]
    for row in rows:
        cells = [f"{100 * row[s]['median_translation_m']:.1f} / {row[s]['median_rotation_deg']:.1f}, "
                 f"{row[s]['reached']}" for s in ("stage_one", "stage_two")]
        if spread:
            cells.append(" / ".join(f"{100 * row[s]['median_spread_m']:.2f}" for s in ("stage_one", "stage_two")))
        lines.append(f"| {row['object']} | {row['n']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.evaluation.first_approach", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="a servable checkpoint folder with a two-stage actor")
    parser.add_argument("--task", default="pick_and_place_fruit", help="the twin's task (default pick_and_place_fruit)")
    parser.add_argument("--episodes", type=int, default=100, help="how many seeds, from --seed on (default 100)")
    parser.add_argument("--reach-tolerance", type=float, nargs=2, default=(0.02, 6.0), metavar=("M", "DEG"),
                        help="as evaluate's: within this distance and grasp angle counts as reached (default 0.02 6)")
    parser.add_argument("--wordings", type=int, default=1,
                        help="ask each seed in this many of the oracle's wordings and table how far the words alone "
                             "move each stage's answer (default 1: wording 0 only)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_common_args(parser)
    parser.set_defaults(seed=100, domain="real")
    return parser


def _body(args) -> dict:
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be at least 1, got {args.episodes}")
    if args.wordings < 1:
        raise ConfigError(f"--wordings must be at least 1, got {args.wordings}")
    if min(args.reach_tolerance) <= 0:
        raise ConfigError(f"--reach-tolerance needs a positive distance and angle, got {args.reach_tolerance}")
    records = first_approaches(args.checkpoint, scenario_from_args(args), args.task,
                               range(args.seed, args.seed + args.episodes), progress=not args.no_progress,
                               wordings=args.wordings)
    rows = summarize(records, tuple(args.reach_tolerance))
    metres, degrees = args.reach_tolerance
    print(f"{args.checkpoint}, {args.task}, domain {args.domain}, seeds {args.seed}-{args.seed + args.episodes - 1}: "
          f"first approach within {100 * metres:g} cm / {degrees:g} deg of the expert's")
    print(format_table(rows))
    return {"checkpoint": args.checkpoint, "task": args.task, "domain": args.domain,
            "reach_tolerance": list(args.reach_tolerance), "objects": rows, "seeds": records}


def main(argv=None) -> int:
    return run_command("evaluation.first_approach", _body, _parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
