"""`python -m racer_real.quickstart`: the whole RACER loop on the embedded default, the Drake twin.

    python -m racer_real.quickstart                 # 5-10 min on 2 CPU cores
    python -m racer_real.quickstart --demos 15 --episodes 10

1. records few-shot demos with guided failure-recovery in the twin's *real* domain (shifted
   colours, lighting, camera jitter, a calibration error and D455 noise): `record_demo`;
2. labels them with rich and simple language: `annotate`;
3. fine-tunes the shipped sim checkpoint on them: `finetune --from-sim`;
4. serves it and runs the closed loop in the real domain of the twin: `evaluate` (which runs
   `serve` and the robot loop of `run`), and prints success per task.

Every stage resumes: rerunning the command continues where it stopped.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from racer_real.cli import run_command
from racer_real.errors import ConfigError, RacerError
from racer_real.station.panda import REPO_ROOT

SHIPPED_CHECKPOINT = REPO_ROOT / "checkpoints" / "racer_sim_tiny"
DEFAULT_OUT = Path("out/quickstart")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.quickstart", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--from-sim", type=Path, default=SHIPPED_CHECKPOINT,
                        help=f"the sim checkpoint to fine-tune (default: the shipped {SHIPPED_CHECKPOINT.name})")
    parser.add_argument("--task", default="all", help="task name or 'all' (default)")
    parser.add_argument("--demos", type=int, default=3, help="few-shot demos per task (default 3; the paper: 15)")
    parser.add_argument("--perturbations", type=int, default=1, help="failure-recovery rollouts per demo (default 1)")
    parser.add_argument("--episodes", type=int, default=3, help="closed-loop test episodes per task (default 3)")
    parser.add_argument("--recipe", type=Path, default=REPO_ROOT / "training" / "finetune_quickstart.yaml",
                        help="fine-tuning recipe")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"everything goes here (default {DEFAULT_OUT})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the demos (test episodes are seeded apart)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the machine-readable result here")
    parser.add_argument("-v", "--verbose", action="store_true")
    return parser


def _stage(name: str, main, argv: list[str], json_path: Path) -> dict:
    print(f"\n== {name}: python -m racer_real.{name} {' '.join(argv)}", flush=True)
    t0 = time.time()
    code = main(argv + ["--json", str(json_path)])
    result = json.loads(json_path.read_text()) if json_path.exists() else {}
    if code != 0:
        raise RacerError(f"{name} failed (exit {code}): {result.get('error', 'see the output above')}")
    result["stage_wall_s"] = round(time.time() - t0, 1)
    return result


def _run(args) -> dict:
    from racer_real import annotate, evaluate, finetune, record_demo

    if not (args.from_sim / "backend.yaml").is_file():
        raise ConfigError(f"{args.from_sim} is not a finished sim checkpoint; build one with "
                          "`python -m racer_real.train STORE --out DIR` (docs/training.md)")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    demos, tuned, results = out / "real_demos", out / "finetuned", out / "eval"
    stages = {}
    stages["record_demo"] = _stage("record_demo", record_demo.main, [
        "--sim", "--domain", "real", "--task", args.task, "--demos", str(args.demos),
        "--perturbations", str(args.perturbations), "--out", str(demos), "--seed", str(args.seed)],
        out / "record_demo.json")
    stages["annotate"] = _stage("annotate", annotate.main, [str(demos)], out / "annotate.json")
    if not (tuned / "backend.yaml").is_file():
        stages["finetune"] = _stage("finetune", finetune.main, [
            "--from-sim", str(args.from_sim), str(demos), "--out", str(tuned), "--recipe", str(args.recipe)],
            out / "finetune.json")
    stages["evaluate"] = _stage("evaluate", evaluate.main, [
        "--checkpoint", f"RACER_from_sim={tuned}", "--task", args.task, "--episodes", str(args.episodes),
        "--domain", "real", "--out", str(results), "--videos", "1"], out / "evaluate.json")
    tasks = stages["evaluate"]["tasks"]
    print("\ntask                  success (twin, real domain)")
    for task, r in tasks.items():
        print(f"{task:<22}{r['successes']}/{r['episodes']}")
    return {"tasks": tasks, "stages": {k: {"wall_s": v.get("stage_wall_s")} for k, v in stages.items()},
            "table": stages["evaluate"].get("table"), "ok": True}


def main(argv=None) -> int:
    return run_command("quickstart", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
