"""`python -m racer_real.record_demo`: demos with guided failure-recovery rollouts, into an episode store.

    python -m racer_real.record_demo --sim --task all --demos 15 --perturbations 3 --out data/sim_demos
    python -m racer_real.record_demo --robot-ip 172.16.0.2 --camera-serial 123456789 \\
        --task open_drawer --demos 15 --perturbations 3 --out data/real_demos

--sim: a scripted operator drives the Drake twin through the task expert. Real hardware: a person
guides the Panda in free-drive from the terminal console (keys are listed on screen); the camera
needs its calibration (calibration/<serial>.yaml, or --calibration FILE).

Each demo is followed by --perturbations rollouts of RACER's perturbation protocol (a mistake at a
crucial keyframe, then the recovery), each kept only when the task still succeeds. --demos is the
number of demos per task the store should hold: rerunning the same command after an interruption
continues where it stopped and records the same episodes it would have (docs/recording.md).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from racer_real.cli import add_common_args, add_device_args, run_command, scenario_from_args, progress_bar
from racer_real.config import load_yaml_file, to_plain
from racer_real.dataset import EpisodeStore
from racer_real.errors import ConfigError
from racer_real.perturbation import PerturbationConfig
from racer_real.recorder.protocol import RecorderConfig, recorded, rng_for, task_counts
from racer_real.tasks import get_task, resolve_tasks

DEFAULT_CALIBRATION_DIR = Path("calibration")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.record_demo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="all", help="task name, 'all' (the four paper tasks) or 'unseen'")
    parser.add_argument("--demos", type=int, default=15, help="demos per task the store should hold (default 15)")
    parser.add_argument("--perturbations", type=int, default=3, help="failure-recovery rollouts per demo (default 3)")
    parser.add_argument("--out", type=Path, required=True, help="the episode store (created when missing)")
    parser.add_argument("--attempts-per-perturbation", type=int, default=RecorderConfig.attempts_per_perturbation,
                        help="fresh mistakes tried when a recovery fails (default %(default)s)")
    parser.add_argument("--perturbation-config", type=Path, metavar="YAML",
                        help="PerturbationConfig fields (noise, bounds, per-task overrides); default: the paper's")
    parser.add_argument("--variation", type=int,
                        help="the goal variation (index into the task's variations). Real hardware: the one the "
                             "person sets up (default 0). Twin: every demo pursues it in the scene its seed lays "
                             "out, so the same --seed records the same scenes with another goal (default: drawn "
                             "from the seed)")
    add_device_args(parser)
    real = parser.add_argument_group("real recording")
    real.add_argument("--calibration", type=Path, metavar="YAML",
                      help="the camera's calibration file (default: CALIBRATION_DIR/<serial>.yaml)")
    real.add_argument("--calibration-dir", type=Path, default=DEFAULT_CALIBRATION_DIR,
                      help=f"where calibrations are saved per serial (default {DEFAULT_CALIBRATION_DIR})")
    add_common_args(parser)
    return parser


def _config(args) -> RecorderConfig:
    if args.demos < 1:
        raise ConfigError(f"--demos must be at least 1, got {args.demos}")
    perturbation = (load_yaml_file(PerturbationConfig, args.perturbation_config) if args.perturbation_config
                    else PerturbationConfig())
    return RecorderConfig(perturbations=args.perturbations, attempts_per_perturbation=args.attempts_per_perturbation,
                          perturbation=perturbation)


def _run_sim(args, store: EpisodeStore, tasks: tuple[str, ...], config: RecorderConfig) -> dict:
    from racer_real.recorder.sim import DemoFailed, record_expert_episode, resume_perturbations
    from racer_real.station import DrakeStation

    scenario = scenario_from_args(args)
    done = recorded(store)
    already = sum(1 for t in tasks for i in done.get(t, {}) if i < args.demos)
    progress = progress_bar(total=len(tasks) * args.demos, initial=already, desc="demos", unit="demo")
    per_task, errors = {}, []
    for task in tasks:
        t0 = time.time()
        before = task_counts(store, task)
        existing = done.get(task, {})
        todo = [i for i in range(args.demos)
                if i not in existing or len(existing[i].slots) < args.perturbations]
        station = DrakeStation(scenario, task=task, seed=args.seed) if todo else None
        for demo_index in todo:
            progress.set_postfix(task=task, demo=demo_index, refresh=False)
            try:
                if demo_index in existing:  # a killed run left this demo's rollouts unfinished
                    resume_perturbations(station, store, existing[demo_index].episode_id, existing[demo_index].slots,
                                         perturbations=args.perturbations, config=config)
                else:
                    # The twin's shifted "real" domain stands in for real demos in sim-to-real runs.
                    record_expert_episode(station, store, perturbations=args.perturbations, config=config,
                                          rng=rng_for(args.seed, task, demo_index), demo_index=demo_index,
                                          variation=args.variation,
                                          domain=scenario.domain.episode_label)
                    progress.update(1)
            except DemoFailed as e:
                errors.append(str(e))
                progress.write(f"error: {e}")
        after = task_counts(store, task)
        per_task[task] = {**after, "written": {k: after[k] - before[k] for k in after},
                          "wall_time_s": round(time.time() - t0, 1)}
    progress.close()
    return {"tasks": per_task, "errors": errors, "ok": not errors}


def _run(args) -> dict:
    tasks = resolve_tasks(args.task)  # unknown names fail here, before anything is opened
    if args.variation is not None:
        for task in tasks:
            count = len(get_task(task).variations())
            if not 0 <= args.variation < count:
                raise ConfigError(f"--variation {args.variation}: task {task} has variations 0..{count - 1}; "
                                  "pick one of those, or record that task on its own")
    config = _config(args)
    real = bool(args.robot_ip or args.camera_serial or args.camera_file)
    if args.sim == real:
        raise ConfigError("choose the twin (--sim) or real hardware (--robot-ip with --camera-serial or "
                          "--camera-file), not both and not neither")
    store = EpisodeStore(args.out, create=True)  # a store from a newer schema is refused here
    if args.sim:
        result = _run_sim(args, store, tasks, config)
    else:
        from racer_real.recorder.console import run_real_session

        result = run_real_session(args, store, tasks, config)
    width = max(len(t) for t in result["tasks"]) if result["tasks"] else 4
    print(f"{'task':<{width}}  demos  perturbation episodes  (written now)")
    for task, r in result["tasks"].items():
        w = r["written"]
        print(f"{task:<{width}}  {r['demos']:>5}  {r['perturbation_episodes']:>21}  "
              f"(+{w['demos']} demos, +{w['perturbation_episodes']} perturbation episodes)")
    written = sum(r["written"]["demos"] + r["written"]["perturbation_episodes"] for r in result["tasks"].values())
    return {"store": str(args.out), "episodes_written": written, "episodes_in_store": len(store),
            "config": to_plain(config), **result}


def main(argv=None) -> int:
    return run_command("record_demo", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
