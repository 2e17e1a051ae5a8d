"""`python -m racer_real.train STORE --out DIR`: pretrain RACER's actor and supervisor in the twin.

    python -m racer_real.train data/sim_aug --out runs/racer_sim                       # tiny, CPU
    python -m racer_real.train data/sim_aug --out runs/racer_sim --recipe training/racer_paper.yaml
    torchrun --nproc-per-node 8 -m racer_real.train data/sim_aug --out runs/racer_sim \\
        --recipe training/racer_paper.yaml                                           # actor on 8 GPUs (DDP)

Writes a RACER checkpoint folder (actor/, supervisor/, backend.yaml, model_card.md/json) that
`python -m racer_real.serve --checkpoint DIR` hosts and `python -m racer_real.finetune --from-sim DIR`
adapts. Re-running the same command resumes from the last checkpoint (docs/training.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from racer_real.cli import add_common_args, run_command
from racer_real.training.cli import add_training_args, recipe_from_args, summarise


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.train", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_training_args(parser, "racer_tiny.yaml")
    parser.add_argument("--wrecks", type=Path, metavar="STORE",
                        help="another store (new scenes) whose catastrophic steps the supervisor's vision tower also "
                             "learns to tell apart, in a recipe with a vision stage on ruin "
                             "(training/supervisor_help_ruin.yaml); the language model sees them only where the recipe's "
                             "supervisor_wreck_repeats asks (training/supervisor_help_wreck_words.yaml)")
    parser.add_argument("--first-steps", type=Path, metavar="STORE",
                        help="another store (new scenes, annotated) whose first steps join the supervisor's training "
                             "samples: more scenes per goal, to learn where the goal's object lies "
                             "(training/supervisor_help_first_look.yaml)")
    add_common_args(parser, station=False)
    return parser


def _run(args) -> dict:
    from racer_real.training.pipeline import pretrain

    return summarise(pretrain(recipe_from_args(args), args.store, args.out, stop_after=args.stop_after,
                              progress=not args.no_progress, part=args.part, wrecks=args.wrecks,
                              first_steps=args.first_steps), args.part)


def main(argv=None) -> int:
    return run_command("train", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
