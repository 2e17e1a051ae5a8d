"""`python -m racer_real.station`: run the scripted experts in the Drake twin.

    python -m racer_real.station --task all --episodes 3 --json out/station.json

Prints per-task success, and saves a contact sheet of the front camera at every keyframe.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from racer_real.cli import add_common_args, run_command, scenario_from_args, progress_bar
from racer_real.errors import RacerError
from racer_real.tasks import resolve_tasks

DEFAULT_OUT = Path("out/station")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.station", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="all", help="task name, 'all' (the four paper tasks) or 'unseen'")
    parser.add_argument("--episodes", type=int, default=3, help="seeded episodes per task (default 3)")
    parser.add_argument("--variation", type=int, help="fix the goal variation (default: drawn per episode)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"contact sheets go here (default {DEFAULT_OUT})")
    parser.add_argument("--no-contact-sheet", action="store_true", help="skip rendering (faster)")
    add_common_args(parser)
    return parser


def run_expert_episode(station, capture: bool) -> dict:
    """One expert episode from the station's current reset; frames of every keyframe if `capture`."""
    frames = [(station.observe().rgb, "start")] if capture else []
    motions, error = [], None
    t0 = time.time()
    try:
        for i, waypoint in enumerate(station.expert_keyframes()):
            result = station.arm.execute(waypoint)
            motions.append({"status": result.status.value, "position_error_m": round(result.position_error_m, 4)})
            if capture:
                frames.append((station.observe().rgb, f"kf {i}: {'open' if waypoint.gripper_open else 'closed'}"))
    except RacerError as e:
        error = str(e)
    return {"seed": station.seed, "variation": station.variation.index, "goal": station.variation.goal,
            "success": station.task_success() and error is None, "keyframes": len(motions), "motions": motions,
            "error": error, "wall_s": round(time.time() - t0, 2), "sim_s": round(station.time, 2), "frames": frames}


def save_contact_sheet(frames: list[tuple[np.ndarray, str]], title: str, path: Path) -> Path:
    from racer_real.viz import contact_sheet

    return contact_sheet([f for f, _ in frames], [c for _, c in frames], path, title=title)


def _run(args) -> dict:
    from racer_real.station import DrakeStation

    if args.episodes < 1:
        raise RacerError(f"--episodes must be at least 1, got {args.episodes}")
    tasks = resolve_tasks(args.task)
    scenario = scenario_from_args(args)
    per_task, sheets = {}, []
    progress = progress_bar(total=len(tasks) * args.episodes, desc="expert episodes", unit="ep")
    for task in tasks:
        station = DrakeStation(scenario, task=task, seed=args.seed)
        if station.meshcat is not None:
            print(f"Meshcat: {station.meshcat.web_url()}")
        episodes = []
        for k in range(args.episodes):
            station.reset(seed=args.seed + k, variation=args.variation)
            episode = run_expert_episode(station, capture=not args.no_contact_sheet and k == 0)
            frames = episode.pop("frames")
            if frames:
                title = f"{task} seed {episode['seed']}: {episode['goal']} ({'success' if episode['success'] else 'FAILED'})"
                sheets.append(save_contact_sheet(frames, title, args.out / f"{task}_seed{episode['seed']}.png"))
            episodes.append(episode)
            progress.update(1)
            progress.set_postfix(task=task, ok=sum(e["success"] for e in episodes), refresh=False)
        per_task[task] = {"episodes": len(episodes), "successes": sum(e["success"] for e in episodes),
                          "episode_results": episodes}
    progress.close()
    width = max(len(t) for t in tasks)
    print(f"{'task':<{width}}  success")
    for task, r in per_task.items():
        print(f"{task:<{width}}  {r['successes']}/{r['episodes']} ({100 * r['successes'] / r['episodes']:.0f}%)")
    total = sum(r["successes"] for r in per_task.values())
    return {"tasks": per_task, "contact_sheets": [str(s) for s in sheets], "successes": total,
            "episodes": sum(r["episodes"] for r in per_task.values()), "ok": True}


def main(argv=None) -> int:
    return run_command("station", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
