"""`python -m racer_real.evaluate`: closed-loop success in the Drake twin, through the real server and loop.

    python -m racer_real.evaluate --checkpoint RACER=runs/racer --checkpoint RVT=runs/rvt \\
        --task all --episodes 10 --seeds 0 1 2 --domain real --out out/eval

For every model variant it starts `python -m racer_real.serve` on a loopback port, then runs the
seeded episodes (per task the paper's 7 regular + 3 goal change of 10; `--goal-change-fraction`)
in worker processes, each a `run --sim`-style robot loop against that server. Results are appended
to OUT/episodes.jsonl as they come, so an interrupted evaluation resumes where it stopped. Writes
OUT/results.md (the table, mean ± std over seed groups), OUT/results.png, and captioned videos
of the first episodes (`--videos`).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import queue
import socket
import subprocess
import sys
import time
from pathlib import Path

from racer_real.cli import run_command, progress_bar
from racer_real.errors import ConfigError, RacerError
from racer_real.evaluation.protocol import EpisodeSpec, EvalConfig, plan_episodes
from racer_real.evaluation.report import bar_chart, summarise, write_table
from racer_real.serving.process import spawn_serve, stop_serve
from racer_real.tasks import resolve_tasks

DEFAULT_OUT = Path("out/eval")
SERVER_START_TIMEOUT_S = 180.0


def build_parser() -> argparse.ArgumentParser:
    from racer_real.station.domain import DOMAIN_NAMES  # here: the station package imports Drake

    parser = argparse.ArgumentParser(prog="python -m racer_real.evaluate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", action="append", required=True, metavar="[LABEL=]DIR",
                        help="a checkpoint folder to evaluate (repeat for a table of variants)")
    parser.add_argument("--task", default="all", help="task, 'all' (the four paper tasks) or 'unseen'")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per task and seed group (default 10)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="seed groups (mean ± std over them)")
    parser.add_argument("--goal-change-fraction", type=float, default=0.3,
                        help="share of each task's episodes whose goal changes mid-episode (default 0.3)")
    parser.add_argument("--domain", choices=DOMAIN_NAMES, default="sim",
                        help="clean twin (sim), its real domain, or one half of it (real_appearance, real_geometry)")
    parser.add_argument("--max-steps", type=int, default=20, help="motions per episode (default 20)")
    parser.add_argument("--instructions", choices=["supervisor", "oracle", "human"], default="supervisor",
                        help="who speaks to the actor: the checkpoint's supervisor (default); oracle = the twin's "
                             "expert as a rich instruction every step (the actor alone); human = RACER+H, a scripted "
                             "human replaces wrong supervisor instructions with simple correct ones")
    parser.add_argument("--reach-tolerance", type=float, nargs=2, default=[0.02, 6.0], metavar=("M", "DEG"),
                        help="oracle / human: an expert keyframe counts as reached within M metres and DEG degrees "
                             "(same gripper state); short of it the instructor asks for it again (default 0.02 6)")
    parser.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 2) - 1),
                        help="episode worker processes (default: cores - 1)")
    parser.add_argument("--videos", type=int, default=2, help="captioned videos of the first N episodes per variant")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"results folder (default {DEFAULT_OUT})")
    parser.add_argument("--scenario", type=Path, help="station scenario YAML (default station/default.yaml)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seeds the oracle's and the human's wording (default 0; the scenes are seeded by --seeds)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the machine-readable result here")
    parser.add_argument("-v", "--verbose", action="store_true")
    return parser


def parse_checkpoints(values: list[str]) -> dict[str, Path]:
    variants = {}
    for value in values:
        label, sep, path = value.partition("=")
        folder = Path(path if sep else label)
        label = label if sep else folder.name
        if not (folder / "backend.yaml").is_file():
            raise ConfigError(f"{folder} is not a finished checkpoint (no backend.yaml); train one with "
                              "`python -m racer_real.train` or `finetune`")
        if label in variants:
            raise ConfigError(f"variant label {label!r} is given twice; use LABEL=DIR to tell them apart")
        variants[label] = folder
    return variants


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(checkpoint: Path, log_path: Path) -> tuple[subprocess.Popen, str]:
    """`python -m racer_real.serve` on a free loopback port, its stderr in `log_path`."""
    endpoint = f"tcp://127.0.0.1:{_free_port()}"
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "w") as log:
        return spawn_serve(checkpoint, endpoint, "--insecure", timeout_s=SERVER_START_TIMEOUT_S, stderr=log), endpoint


def _worker(todo: mp.Queue, done: mp.Queue, endpoint: str, log_dir: str, scenario: str | None) -> None:
    from racer_real.evaluation.worker import WorkerState, close, run_episode

    state = WorkerState()
    try:
        while True:
            spec = todo.get()
            if spec is None:
                return
            try:
                done.put(run_episode(state, spec, endpoint, Path(log_dir), scenario))
            except Exception as e:  # one broken episode is recorded as a failure, the rest go on
                done.put({"key": spec.key, "error": f"{type(e).__name__}: {e}", **spec.__dict__, "success": False})
    finally:
        close(state)


def run_variant(specs: list[EpisodeSpec], checkpoint: Path, out: Path, workers: int, scenario: str | None,
                progress, results_file) -> list[dict]:
    server, endpoint = start_server(checkpoint, out / "logs" / f"serve-{specs[0].variant}.log")
    ctx = mp.get_context("spawn")  # Drake and VTK do not survive fork
    todo, done = ctx.Queue(), ctx.Queue()
    for spec in specs:
        todo.put(spec)
    procs = [ctx.Process(target=_worker, args=(todo, done, endpoint, str(out / "logs"), scenario), daemon=True)
             for _ in range(min(workers, len(specs)))]
    for p in procs:
        todo.put(None)
        p.start()
    records = []
    try:
        while len(records) < len(specs):
            try:
                record = done.get(timeout=5.0)
            except queue.Empty:
                if not any(p.is_alive() for p in procs):
                    raise RacerError("every evaluation worker died; see the log above") from None
                continue
            records.append(record)
            results_file.write(json.dumps(record, default=str) + "\n")
            results_file.flush()
            os.fsync(results_file.fileno())
            progress.update(1)
            progress.set_postfix(variant=record["variant"], ok=sum(r["success"] for r in records), refresh=False)
    finally:
        for p in procs:
            p.join(timeout=30)
            if p.is_alive():
                p.kill()
        stop_serve(server, graceful=True)
    return records


def _videos(records: list[dict], n: int) -> list[str]:
    from racer_real.runtime.episode_log import replay

    written = []
    for variant in sorted({r["variant"] for r in records}):
        for r in [r for r in records if r["variant"] == variant and r.get("log_folder")][:n]:
            try:
                written.append(str(replay(r["log_folder"], Path(r["log_folder"]) / "replay.mp4")))
            except RacerError as e:
                print(f"warning: no video for {r['key']}: {e}", file=sys.stderr)
    return written


def _run(args) -> dict:
    variants = parse_checkpoints(args.checkpoint)
    tasks = resolve_tasks(args.task)
    config = EvalConfig(tasks=tasks, episodes=args.episodes, goal_change_fraction=args.goal_change_fraction,
                        seed_groups=tuple(args.seeds), max_steps=args.max_steps, domain=args.domain,
                        protocol="unseen" if args.task == "unseen" else "regular", instructions=args.instructions,
                        reach_tolerance=tuple(args.reach_tolerance), wording_seed=args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    results_path = args.out / "episodes.jsonl"
    previous = {}
    if results_path.exists():
        for line in results_path.read_text().splitlines():
            if line.strip():
                record = json.loads(line)
                previous[record["key"]] = record  # the last record of a key counts
    previous = {k: r for k, r in previous.items() if not r.get("error")}  # an episode that crashed runs again
    specs = plan_episodes(config, list(variants))
    todo = [s for s in specs if s.key not in previous]
    print(f"{len(specs)} episodes planned, {len(specs) - len(todo)} already done (resuming)", flush=True)
    started = time.time()
    progress = progress_bar(total=len(todo), desc="evaluation episodes", unit="ep")
    with open(results_path, "a") as results_file:
        for variant, checkpoint in variants.items():
            mine = [s for s in todo if s.variant == variant]
            if mine:
                run_variant(mine, checkpoint, args.out, args.workers, str(args.scenario) if args.scenario else None,
                            progress, results_file)
    progress.close()
    wanted = {s.key for s in specs}
    records = [json.loads(l) for l in results_path.read_text().splitlines() if l.strip()]
    records = list({r["key"]: r for r in records if r["key"] in wanted}.values())
    summary = summarise(records)
    preamble = (f"Closed-loop success (%) in the Drake twin, domain `{args.domain}`, {args.episodes} episodes per "
                f"task and seed group, seed groups {list(args.seeds)}, goal change in the last "
                f"{args.goal_change_fraction:.0%} of each task's episodes; instructions from the "
                f"{args.instructions}{f' (wording seed {args.seed})' if args.instructions != 'supervisor' else ''}; "
                f"mean ± std over seed groups.")
    table = write_table(summary, tasks, args.out / "results.md", preamble)
    chart = bar_chart(summary, tasks, args.out / "results.png", f"success in the twin ({args.domain} domain)")
    print((args.out / "results.md").read_text())
    videos = _videos(records, args.videos)
    errors = [r for r in records if r.get("error")]
    per_task = {v: {t: {"episodes": s[t]["episodes"], "successes": s[t]["successes"]} for t in tasks if t in s}
                for v, s in summary.items()}
    return {"tasks": per_task[next(iter(per_task))] if len(per_task) == 1 else per_task, "variants": summary,
            "table": str(table), "chart": str(chart), "videos": videos, "episodes_file": str(results_path),
            "errors": len(errors), "eval_wall_s": round(time.time() - started, 1), "ok": not errors}


def main(argv=None) -> int:
    return run_command("evaluate", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
