"""`python -m racer_real.augment STORE --out STORE`: failure-recovery augmentation in the Drake twin.

    python -m racer_real.augment data/sim_demos --out data/sim_aug --candidates 20 --keep 5 --json aug.json

For every expert demo recorded in the twin: crucial keyframes -> perturbations (the paper's
distributions) -> rollouts in the twin (expert prefix, mistake, one- or two-step recovery, rest of
the expert); successful rollouts are kept (up to --keep of --candidates per keyframe), catastrophic
ones are stored labelled as such. Demos of the twin's "real" domain roll out there (--domain real).
Episodes of a real arm are only checked and labelled (no rollouts). Parallel
over episodes (--workers, default all cores), resumable (rerun the same command), deterministic
for a --seed. Details: docs/augment_annotate.md.
"""

from __future__ import annotations

import argparse
import collections
import logging
import os
import sys
from pathlib import Path

from racer_real.augmentation.config import AugmentConfig
from racer_real.augmentation.runner import RunSettings, augment_store
from racer_real.cli import add_common_args, run_command
from racer_real.config import load_yaml_file
from racer_real.errors import ConfigError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.augment", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store", type=Path, help="episode store with the expert demos")
    parser.add_argument("--out", type=Path, help="store for the augmented episodes (default: STORE itself)")
    parser.add_argument("--config", type=Path, metavar="YAML", help="AugmentConfig YAML (per-task overrides too)")
    parser.add_argument("--candidates", type=int, help="rollouts tried per crucial keyframe (config default 20; "
                                                       "0 with --keep 0: only --mistakes-from's)")
    parser.add_argument("--keep", type=int, help="successful rollouts kept per crucial keyframe (config default 5)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    parser.add_argument("--mistakes-from", type=Path, metavar="CKPT",
                        help="also roll out this checkpoint's own wrong answer at every crucial keyframe as a "
                             "mistake (DAgger-style; served as its backend.yaml says, the demos' instructions "
                             "as the operator's: annotate the demos first)")
    parser.add_argument("--limit", type=int, help="augment at most this many source episodes (a quick look)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_common_args(parser)
    return parser


def _table(result: dict) -> dict:
    per_task: dict = collections.defaultdict(lambda: collections.Counter())
    for s in result["summaries"]:
        if "tried" in s:
            c = per_task[s["task"]]
            c["sources"] += 1
            c["tried"] += s["tried"]
            c["kept"] += s["kept"]
            c["catastrophic"] += s["catastrophic"]
            c["episodes_written"] += len(s["written"])
            for k, v in s.get("policy", {}).items():
                c[f"policy_{k}"] += v
    return {task: dict(c, kept_ratio=round(c["kept"] / c["tried"], 3) if c["tried"] else None)
            for task, c in sorted(per_task.items())}


def _run(args) -> dict:
    if args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    config = load_yaml_file(AugmentConfig, args.config) if args.config else AugmentConfig()
    config = config.with_counts(args.candidates, args.keep)
    logging.getLogger("racer_real.dataset.store").setLevel(logging.WARNING)  # one line per commit drowns the bar
    if args.meshcat:
        raise ConfigError("--meshcat is not supported by augment (worker processes render off-screen)")
    if config.perturbation.candidates_per_keyframe == 0 and not args.mistakes_from:
        raise ConfigError("--candidates 0 samples no mistakes: with nothing from --mistakes-from either there is "
                          "nothing to roll out")
    if args.mistakes_from and not (args.mistakes_from / "backend.yaml").is_file():
        raise ConfigError(f"--mistakes-from {args.mistakes_from}: no backend.yaml there; pass a checkpoint folder "
                          "that `python -m racer_real.serve` can host (train one with `python -m racer_real.train`)")
    settings = RunSettings(source=str(args.store), out=str(args.out or args.store), config=config, seed=args.seed,
                           scenario=str(args.scenario) if args.scenario else None,
                           camera_pose=tuple(args.camera_pose) if args.camera_pose else None,
                           domain=args.domain, mistakes_from=str(args.mistakes_from) if args.mistakes_from else None)
    result = augment_store(settings, workers=args.workers, limit=args.limit, progress=not args.no_progress)
    table = _table(result)
    p = config.perturbation
    print(f"augment: {result['sources']} sources, {result['workers']} workers, {result['wall_time_s']:.0f} s "
          f"({p.candidates_per_keyframe} tried / {p.keep_per_keyframe} kept per keyframe); "
          f"{result['skipped_done']} already done, {result['real_checked']} real episodes checked")
    print(f"{'task':<24}{'sources':>8}{'tried':>7}{'kept':>6}{'ratio':>7}{'catastr.':>9}{'written':>8}")
    for task, c in table.items():
        ratio = f"{c['kept_ratio']:.2f}" if c["kept_ratio"] is not None else "-"
        print(f"{task:<24}{c['sources']:>8}{c['tried']:>7}{c['kept']:>6}{ratio:>7}{c['catastrophic']:>9}"
              f"{c['episodes_written']:>8}")
    for task, c in table.items():
        if "policy_asked" in c:
            print(f"{task}: the policy missed {c['policy_missed']} of {c['policy_asked']} crucial keyframes; "
                  f"{c['policy_kept']} of its misses recovered and kept, {c['policy_catastrophic']} catastrophic")
    for e in result["errors"]:
        print(f"error: {e['episode']}: {e.get('error') or '; '.join(e.get('problems', []))}", file=sys.stderr)
    return {**result, "by_task": table, "candidates_per_keyframe": p.candidates_per_keyframe,
            "keep_per_keyframe": p.keep_per_keyframe, "ok": not result["errors"]}


def main(argv=None) -> int:
    return run_command("augment", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
