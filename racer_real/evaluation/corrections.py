"""`python -m racer_real.evaluation.corrections OUT`: does the actor follow a correction? Asked against made moves.

    python -m racer_real.evaluation.corrections out/eval --variant from_sim --task pick_and_place_fruit \\
        --failed --json out/corrections.json

An oracle-instructed evaluation says how often a retry reaches its keyframe (`evaluate`'s "after a
miss" column), not why it does not. This replays the evaluation's episodes (`OUT/episodes.jsonl` and
their logs) in the twin, the logged waypoints one by one, with the oracle beside them, and compares
at every step the move the instruction asked for (the expert keyframe minus the hand) with the move
the actor made (its waypoint minus the hand): how long each was, how much of the asked move the
made one covers along it (1 = all of it, 0 = none, below 0 = away), and how far from the keyframe it
ended, split into first tries and retries, hand open and closed. An actor that answers a correction
where it already stands moves about 1 cm in no particular direction (along near 0). The replay checks
itself against the log: an episode whose hand leaves the logged pose by more than 5 mm (another
scenario or twin than the evaluation's) stops there and is counted. Oracle-instructed episodes
only (under `human` the actor heard the supervisor's words whenever they were judged right); --seed
is unused (nothing is random).
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import numpy as np

from racer_real.cli import add_common_args, progress_bar, run_command
from racer_real.errors import ConfigError

REPLAY_TOLERANCE_M = 0.005  # the replayed hand this far from the logged one: not the evaluation's twin


def _log_folder(out: Path, record: dict) -> Path:
    """The record's episode log: as written (relative to where evaluate ran), or under OUT/logs."""
    written = Path(record["log_folder"])
    for folder in (written, out / "logs" / written.name):
        if (folder / "events.jsonl").is_file():
            return folder
    raise ConfigError(f"episode {record['key']}: no log at {written} nor at {out / 'logs' / written.name}; run "
                      "this from the folder evaluate ran in, or keep OUT's logs/ beside its episodes.jsonl")


def replay(out: Path, records: list[dict], scenario_path: Path | None = None, progress: bool = True) -> dict:
    """{"moves": one row per replayed step, "diverged": keys of episodes that left their log}."""
    from racer_real.contracts import Waypoint
    from racer_real.evaluation.instructor import ExpertInstructor
    from racer_real.runtime.environment import SimEnvironment
    from racer_real.runtime.episode_log import read_events
    from racer_real.station import DrakeStation, load_scenario

    stations, instructors, moves, diverged = {}, {}, [], []
    for record in progress_bar(records, desc="replayed episodes", disable=not progress):
        task, domain = record["task"], record["domain"]
        if (task, domain) not in stations:
            stations[task, domain] = DrakeStation(load_scenario(scenario_path, domain=domain), task=task, seed=0)
        station = stations[task, domain]
        station.reset(seed=record["seed"])
        tolerance = tuple(record["reach_tolerance"])
        key = (record["instructions"], tolerance, record.get("wording_seed", 0))
        if key not in instructors:
            instructors[key] = ExpertInstructor(record["instructions"], scenario_path, seed=key[2],
                                                reach_tolerance=tolerance)
        instructor = instructors[key]
        env = SimEnvironment(station, episode_id=record["key"].replace("|", "-"))
        instructor.start(env, wording_key=record["key"].split("|", 1)[1])
        goal = env.goal
        for event in read_events(_log_folder(out, record)):
            if event["type"] != "step":
                continue
            if event["goal"] != goal:  # the goal change the loop made before this step
                goal = event["goal"]
                env.change_goal(goal)
            observation = env.observe()
            hand = observation.X_BaseEE[:3, 3]
            if np.linalg.norm(hand - np.asarray(event["ee_position"])) > REPLAY_TOLERANCE_M:
                diverged.append(record["key"])
                break
            if instructor.before_step(observation, goal) is None:  # the expert has nothing left to ask
                break
            waypoint = Waypoint.from_array(np.asarray(event["waypoint"], dtype=float))
            asked, made = instructor.asked.position - hand, waypoint.position - hand
            asked_m = float(np.linalg.norm(asked))
            moves.append({"key": record["key"], "task": task, "step": event["index"],
                          "retry": instructor.asking_again, "hand_open": bool(observation.gripper_open),
                          "asked_m": asked_m, "moved_m": float(np.linalg.norm(made)),
                          "along": float(made @ asked / asked_m ** 2) if asked_m > 1e-6 else None,
                          "left_m": float(np.linalg.norm(asked - made)), "tolerance_m": tolerance[0]})
            station.arm.execute(waypoint)
            instructor.executed(observation, waypoint)
    for instructor in instructors.values():
        instructor.close()
    return {"moves": moves, "diverged": diverged}


def summarize(moves: list[dict]) -> list[dict]:
    """Per task, first try or retry, hand open or closed: medians of the asked and made moves."""
    groups = collections.defaultdict(list)
    for m in moves:
        groups[m["task"], "retry" if m["retry"] else "first try", "open" if m["hand_open"] else "closed"].append(m)
    rows = []
    for (task, motion, hand), group in sorted(groups.items()):
        along = [m["along"] for m in group if m["along"] is not None]
        rows.append({"task": task, "motion": motion, "hand": hand, "moves": len(group),
                     "median_asked_m": float(np.median([m["asked_m"] for m in group])),
                     "median_moved_m": float(np.median([m["moved_m"] for m in group])),
                     "median_along": float(np.median(along)) if along else None,
                     "median_left_m": float(np.median([m["left_m"] for m in group])),
                     "within_tolerance": float(np.mean([m["left_m"] <= m["tolerance_m"] for m in group]))})
    return rows


def format_table(rows: list[dict]) -> str:
    lines = ["| task | motion | hand | moves | asked (cm) | moved (cm) | along the asked move | left (cm) "
             "| ended within reach (distance) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        along = "–" if r["median_along"] is None else f"{r['median_along']:.2f}"
        lines.append(f"| {r['task']} | {r['motion']} | {r['hand']} | {r['moves']} | {100 * r['median_asked_m']:.1f} "
                     f"| {100 * r['median_moved_m']:.1f} | {along} | {100 * r['median_left_m']:.1f} "
                     f"| {100 * r['within_tolerance']:.0f}% |")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.evaluation.corrections", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path, help="an evaluate --out folder (episodes.jsonl and logs/)")
    parser.add_argument("--variant", action="append", help="only this checkpoint label (repeatable; default all)")
    parser.add_argument("--task", action="append", help="only this task (repeatable; default all)")
    parser.add_argument("--wording", type=int, help="only the episodes of this evaluate --seed (default all)")
    parser.add_argument("--failed", action="store_true", help="only the failed episodes")
    parser.add_argument("--scenario", type=Path, metavar="YAML",
                        help="the station scenario evaluate ran with (default: station/default.yaml)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_common_args(parser, station=False)
    return parser


def _body(args) -> dict:
    path = args.out / "episodes.jsonl"
    if not path.is_file():
        raise ConfigError(f"{args.out} holds no episodes.jsonl: pass the --out folder of an evaluation")
    records = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    latest = {r["key"]: r for r in records if not r.get("error")}  # a resumed episode's last record stands
    chosen = [r for r in latest.values()
              if r.get("instructions") == "oracle"
              and (not args.variant or r["variant"] in args.variant) and (not args.task or r["task"] in args.task)
              and (args.wording is None or r.get("wording_seed", 0) == args.wording)
              and not (args.failed and r["success"])]
    if not chosen:
        raise ConfigError(f"no oracle-instructed episode in {path} matches the filters "
                          f"(variants {sorted({r['variant'] for r in latest.values()})}, "
                          f"tasks {sorted({r['task'] for r in latest.values()})})")
    result = replay(args.out, chosen, args.scenario, progress=not args.no_progress)
    rows = summarize(result["moves"])
    print(f"{args.out}: {len(chosen)} episodes replayed with the oracle beside them"
          + (f", {len(result['diverged'])} left their log and were cut there" if result["diverged"] else ""))
    print(format_table(rows))
    return {"out": str(args.out), "episodes": len(chosen), "rows": rows, **result}


def main(argv=None) -> int:
    return run_command("evaluation.corrections", _body, _parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
