"""`python -m racer_real.training.heldout CHECKPOINT STORE`: the supervisor's replies on held-out episodes.

    python -m racer_real.training.heldout runs/sup_help data/aug120help --json out/heldout.json

The store's validation split by the checkpoint's own recipe (the validation_fraction and seed it
trained with, so none of these episodes was trained on), every supervisor sample in it (or
--samples N spread through them): instruction agreement and its parts (movement directions,
gripper action, target object, parsed from both texts), assessment accuracy, ask-for-help recall
on the catastrophic steps and false alarms on the others, per task and overall, and by step kind
(first step, after a success, after a failure); `--json` also keeps every reply beside its target.

`--help-bias B` scores the supervisor as served with `supervisor_help_bias: B` in backend.yaml
(readier to ask for help). Choose B on a store of other scenes, never trained on, scored whole
(`--split all`), then report the held-out split at that B:

    python -m racer_real.training.heldout runs/sup data/calib_help --split all --help-bias 2

`--images shuffled` gives every sample the image of another sample of the same split (a derangement
drawn from --seed): the scores a supervisor keeps without its own image are what it reads from the text
alone. If they do not drop, it is not looking.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from racer_real.cli import add_common_args, progress_bar, run_command
from racer_real.language.prompt import Assessment

COLUMNS = (("samples", "samples", "{:d}"), ("instruction_agreement", "agree", "{:.1%}"),
           ("directions_agreement", "dirs", "{:.1%}"), ("gripper_agreement", "grip", "{:.1%}"),
           ("objects_agreement", "objs", "{:.1%}"), ("assessment_accuracy", "assess", "{:.1%}"),
           ("catastrophic_samples", "catastr", "{:d}"), ("ask_for_help_recall", "help", "{:.1%}"),
           ("false_help_rate", "false help", "{:.1%}"))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.training.heldout", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path, help="RACER checkpoint folder with a supervisor/ (train's --out)")
    parser.add_argument("store", type=Path, help="the store it trained on (or one with the same episode families)")
    parser.add_argument("--recipe", type=Path, help="recipe whose split to use (default: the checkpoint's recipe.yaml)")
    parser.add_argument("--split", choices=("validation", "all"), default="validation",
                        help="validation: the recipe's held-out episodes (default); all: every episode of the store "
                             "(one the supervisor never trained on, e.g. for choosing --help-bias)")
    parser.add_argument("--help-bias", type=float, default=0.0,
                        help="logits added to the call for help, as backend.yaml's supervisor_help_bias (default 0)")
    parser.add_argument("--images", choices=("own", "shuffled"), default="own",
                        help="own: each sample's front image (default); shuffled: another sample's, to measure "
                             "how much of the score the image carries")
    parser.add_argument("--samples", type=int, help="score this many held-out samples, spread evenly (default: all)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_common_args(parser, station=False)
    return parser


STEP_KINDS = ("first step", "after success", "after failure")


def step_kind(sample) -> str:
    """Which of STEP_KINDS a sample is: its prompt's first-step form, or the assessment its target gives."""
    if sample.prev_instruction is None:
        return "first step"
    return "after failure" if sample.assessment is Assessment.FAILURE else "after success"


def table(per_task: dict[str, dict], first_column: str = "task") -> str:
    lines = [f"{first_column:<24}" + "".join(f"{title:>11}" for _, title, _ in COLUMNS)]
    for task, metrics in per_task.items():
        # First steps have no assessment to judge: their accuracy is nan, shown as no value.
        cells = [fmt.format(metrics[key]) if key in metrics and metrics[key] == metrics[key] else "-"
                 for key, _, fmt in COLUMNS]
        lines.append(f"{task:<24}" + "".join(f"{c:>11}" for c in cells))
    return "\n".join(lines)


def image_donors(count: int, seed: int) -> np.ndarray:
    """For each of `count` samples, the index of the sample whose image it gets: a random derangement
    (no sample keeps its own) when there are two or more."""
    if count < 2:
        return np.arange(count)
    rng = np.random.default_rng(seed)
    # A random permutation shifted by a random non-zero offset along its own cycle leaves no sample its image.
    order = rng.permutation(count)
    donor = np.empty(count, dtype=int)
    donor[order] = np.roll(order, int(rng.integers(1, count)))
    return donor


def _scores_by(key, groups, samples, replies, names) -> dict[str, dict]:
    """reply_metrics of each group (in the order given) that has samples, a group being key(sample)."""
    from racer_real.training.validate import reply_metrics

    scores = {}
    for group in groups:
        picked = [(s, r) for s, r in zip(samples, replies) if key(s) == group]
        if picked:
            scores[group] = reply_metrics([s for s, _ in picked], [r for _, r in picked], names)
    return scores


def _run(args) -> dict:
    import torch

    from racer_real.errors import ConfigError
    from racer_real.supervisor import Supervisor
    from racer_real.training.checkpoint import RECIPE_FILE, RacerCheckpoint
    from racer_real.training.data import load_split, scene_object_names, supervisor_samples
    from racer_real.training.pipeline import spread
    from racer_real.training.recipe import load_recipe
    from racer_real.training.validate import reply_metrics, supervisor_replies

    checkpoint = RacerCheckpoint(args.checkpoint)
    if not checkpoint.has_supervisor:
        raise ConfigError(f"{args.checkpoint} has no supervisor/ to score; give a checkpoint trained with one")
    recipe = load_recipe(args.recipe or checkpoint.root / RECIPE_FILE)
    torch.set_num_threads(args.threads)
    split = load_split(args.store, recipe)
    episodes = split.validation if args.split == "validation" else split.train + split.validation
    samples = supervisor_samples(episodes, recipe)
    if args.samples is not None:
        samples = spread(samples, args.samples)
    donors = np.arange(len(samples))  # whose image each sample is scored with
    if args.images == "shuffled":
        donors = image_donors(len(samples), args.seed)
        samples = [dataclasses.replace(s, image=samples[j].image, previous_image=samples[j].previous_image)
                   for s, j in zip(samples, donors)]
    if not samples:
        raise ConfigError(f"{args.store} has no held-out supervisor samples for recipe {recipe.name}: annotate it "
                          "(python -m racer_real.annotate) or raise the recipe's validation_fraction")
    names = scene_object_names(episodes)
    supervisor = Supervisor.from_pretrained(checkpoint.supervisor_dir, help_bias=args.help_bias)
    replies = supervisor_replies(supervisor, samples, progress=lambda items: progress_bar(
        items, desc="held-out", unit="sample", disable=args.no_progress))
    per_task = _scores_by(lambda s: s.task, sorted({s.task for s in samples}), samples, replies, names)
    per_task["all"] = reply_metrics(samples, replies, names)
    # Recoveries are where the image has to be read: the text alone says only that a step failed.
    per_kind = _scores_by(step_kind, STEP_KINDS, samples, replies, names)
    which = "held-out" if args.split == "validation" else "all"
    print(f"{args.checkpoint}: {len(samples)} {which} samples of {len(episodes)} episodes in {args.store}, "
          f"help bias {args.help_bias:g}" + (", images shuffled" if args.images == "shuffled" else ""))
    print(table(per_task))
    print(table(per_kind, "step kind"))
    # Every reply beside what it should have said, so the misses can be read afterwards (--json).
    replies_out = [{"episode": s.episode_id, "step": s.step_index, "task": s.task, "target": s.target,
                    "reply": r.raw, "help_expected": s.ask_for_help, "help_asked": r.ask_for_help,
                    "image_of": {"episode": samples[j].episode_id, "step": samples[j].step_index}}
                   for s, r, j in zip(samples, replies, donors)]
    return {"checkpoint": str(args.checkpoint), "store": str(args.store), "recipe": recipe.name,
            "split": args.split, "help_bias": args.help_bias, "images": args.images,
            "episodes": len(episodes), "metrics": per_task, "metrics_by_step_kind": per_kind,
            "replies": replies_out, "ok": True}


def main(argv=None) -> int:
    return run_command("heldout", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
