"""Command-line pieces shared by `python -m racer_real.train` and `python -m racer_real.finetune`."""

from __future__ import annotations

import argparse
from pathlib import Path

TRAINING_DIR = Path(__file__).resolve().parents[2] / "training"


def add_training_args(parser: argparse.ArgumentParser, default_recipe: str) -> None:
    parser.add_argument("store", type=Path, help="episode store to train on (python -m racer_real.dataset stats STORE)")
    parser.add_argument("--out", type=Path, required=True, help="RACER checkpoint folder to write (resumed if it exists)")
    parser.add_argument("--recipe", type=Path, default=TRAINING_DIR / default_recipe,
                        help=f"training recipe YAML (default training/{default_recipe})")
    parser.add_argument("--stop-after", type=int, metavar="STEP",
                        help="stop the actor at this step (resumable: run again without it to finish)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars (logs only)")
    parser.add_argument("--part", choices=["both", "actor", "supervisor"], default="both",
                        help="train only the actor or only the supervisor (run both at once, e.g. one per core, "
                             "into the same --out); default both, actor first")


def recipe_from_args(args):
    from racer_real.training.recipe import load_recipe

    seed = {"train": {"seed": args.seed}}
    return load_recipe(args.recipe, {"seed": args.seed, "actor_overrides": seed, "supervisor_overrides": seed})


def summarise(report, part: str = "both") -> dict:
    """Print the outcome and return the JSON result of a training command."""
    card = report.card
    actor = card["metrics"]["actor"]
    if part == "supervisor":
        print(f"{report.mode}: supervisor part (the actor is at step {report.actor_step} of {report.actor_total_steps})")
    else:
        print(f"{report.mode}: actor steps {report.actor_start_step} -> {report.actor_step} of "
              f"{report.actor_total_steps} ({actor.get('s_per_step', float('nan')):.2f} s/step)")
    for stage, metrics in card["metrics"].items():
        shown = {k: round(v, 4) if isinstance(v, float) else v for k, v in metrics.items()
                 if not isinstance(v, (list, dict))}
        print(f"  {stage}: {shown}")
    print(f"  wall time: { {k: round(v, 1) for k, v in card['wall_time_s'].items()} }")
    if report.finished:
        print(f"checkpoint: {report.out_dir} (serve it: python -m racer_real.serve --checkpoint {report.out_dir})")
    elif report.actor_step < report.actor_total_steps:
        how = "with --part actor (or both)" if part == "supervisor" else "without --stop-after"
        print(f"the actor is at step {report.actor_step} of {report.actor_total_steps}: run the same command {how} "
              "to continue")
    else:
        print("the actor is done but the supervisor is not: run the same command with --part supervisor (or both)")
    return {"out_dir": str(report.out_dir), "mode": report.mode, "finished": report.finished,
            "actor_start_step": report.actor_start_step, "actor_step": report.actor_step,
            "actor_total_steps": report.actor_total_steps, "metrics": card["metrics"],
            "training_wall_time_s": card["wall_time_s"], "data": card["data"], "ok": True}
