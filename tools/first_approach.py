"""The first approach of a two-stage actor, per goal object: does it land within the oracle's reach?

    python tools/first_approach.py runs/ft_dagger3 --task pick_and_place_fruit --domain real --seeds 100 100

A closed-loop episode that stops at its first keyframe says only that it stopped. This resets the
twin to each seed, asks the served actor for its first waypoint from home (with the oracle's first
instruction, test-time augmentation as backend.yaml sets it) once with stage one alone and once
refined by stage two, and tables per goal object the median position and grasp-yaw errors against
the expert's first keyframe and how many land within the evaluation's reach tolerance. Keep the
seeds away from the evaluation's (seed group 0 is seeds 0-19 per task): these are for diagnosis.
"""

from __future__ import annotations

import argparse
import collections
import sys

import numpy as np

from racer_real.dataset.schema import grasp_angle_deg
from racer_real.errors import RacerError
from racer_real.evaluation.instructor import ExpertInstructor
from racer_real.runtime.environment import SimEnvironment
from racer_real.serving.backend import load_backend
from racer_real.station import DrakeStation, load_scenario


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument("checkpoint", help="a servable checkpoint folder with a two-stage actor")
    parser.add_argument("--task", default="pick_and_place_fruit")
    parser.add_argument("--domain", default="real", help="sim, real, real_geometry or real_appearance")
    parser.add_argument("--seeds", type=int, nargs=2, default=(100, 100), metavar=("FIRST", "COUNT"))
    parser.add_argument("--reach-tolerance", type=float, nargs=2, default=(0.02, 6.0), metavar=("M", "DEG"))
    args = parser.parse_args(argv)

    if args.seeds[1] < 1:
        parser.error("--seeds FIRST COUNT needs COUNT >= 1")
    try:
        policy = load_backend(args.checkpoint).actor
        station = DrakeStation(load_scenario(None, domain=args.domain), task=args.task, seed=0)
    except RacerError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if getattr(policy, "stage_two", None) is None:
        print(f"error: {args.checkpoint} serves no two-stage actor; this compares the two stages", file=sys.stderr)
        return 2
    instructor = ExpertInstructor("oracle")
    errors = collections.defaultdict(list)  # object -> [(stage one cm, deg), (stage two cm, deg)] per seed
    first, count = args.seeds
    for seed in range(first, first + count):
        station.reset(seed=seed)
        env = SimEnvironment(station, episode_id=f"first-approach-{seed}")
        instructor.start(env)
        observation, goal = env.observe(), env.goal
        text = instructor.before_step(observation, goal)
        keyframe = station.expert_keyframes()[0]
        refined = policy.predict(observation, goal, text)
        stage_two, policy.stage_two = policy.stage_two, None  # stage one's answer alone
        try:
            plain = policy.predict(observation, goal, text)
        finally:
            policy.stage_two = stage_two
        name = " ".join(station.variation.goal.split()[:4])
        errors[name].append([(100 * np.linalg.norm(w.position - keyframe.position),
                              grasp_angle_deg(w.quat_xyzw, keyframe.quat_xyzw)) for w in (plain, refined)])
    metres, degrees = args.reach_tolerance
    print(f"{args.checkpoint}, {args.task}, domain {args.domain}, seeds {first}-{first + count - 1}: first approach "
          f"within {100 * metres:g} cm / {degrees:g} deg of the expert's")
    print("| goal | seeds | stage one: cm / deg (median), reached | with stage two: cm / deg (median), reached |")
    print("|---|---|---|---|")
    for name, rows in sorted(errors.items()):
        e = np.array(rows)  # (seeds, stage, [cm, deg])
        cells = [f"{np.median(e[:, s, 0]):.1f} / {np.median(e[:, s, 1]):.1f}, "
                 f"{int(((e[:, s, 0] <= 100 * metres) & (e[:, s, 1] <= degrees)).sum())}" for s in (0, 1)]
        print(f"| {name} | {len(e)} | {cells[0]} | {cells[1]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
