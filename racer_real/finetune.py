"""`python -m racer_real.finetune --from-sim DIR STORE --out DIR`: adapt a sim-pretrained RACER
to a few real demos (the paper: 15 per task, each with 3 perturbations).

    python -m racer_real.finetune --from-sim runs/racer_sim data/real --out runs/racer_ft
    python -m racer_real.finetune --scratch data/real --out runs/racer_scratch   # the comparison

The actor is fine-tuned in full, the supervisor with LoRA (training/finetune_*.yaml; the paper:
actor 15 epochs lr 1.5e-3 batch 24 LAMB, supervisor 2 epochs lr 1e-5 batch 32). `--scratch`
trains the same recipe from random weights (the supervisor from its base model where the
recipe names one). STORE is a real store recorded with `record_demo`, or one of the twin's
"real" domain (`record_demo --sim --domain real`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from racer_real.cli import add_common_args, run_command
from racer_real.training.cli import add_training_args, recipe_from_args, summarise


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.finetune", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    start = parser.add_mutually_exclusive_group(required=True)
    start.add_argument("--from-sim", type=Path, metavar="DIR", help="the sim checkpoint (python -m racer_real.train)")
    start.add_argument("--scratch", action="store_true", help="train the same recipe from random weights instead")
    add_training_args(parser, "finetune_tiny.yaml")
    parser.add_argument("--replay", type=Path, metavar="STORE",
                        help="also train the actor on this store's corrections (the recipe's replay_transitions, "
                             "default recovery and intermediate steps), e.g. the sim data the checkpoint learned its "
                             "recoveries from, so that the few real demos do not unlearn them")
    add_common_args(parser, station=False)
    return parser


def _run(args) -> dict:
    from racer_real.training.pipeline import finetune

    report = finetune(recipe_from_args(args), args.store, args.out, from_sim=None if args.scratch else args.from_sim,
                      stop_after=args.stop_after, progress=not args.no_progress, part=args.part,
                      replay=args.replay)
    return summarise(report, args.part)


def main(argv=None) -> int:
    return run_command("finetune", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
