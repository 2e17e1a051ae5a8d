"""`python -m racer_real.dataset validate|stats|show|clean`: check, count and look at an episode store.

  validate STORE                   check every episode against the schema (exit 1 if any is invalid)
  stats STORE [--json PATH]        counts per task / transition type, language richness once annotated
  show STORE EPISODE --out PNG     contact sheet of an episode's keyframes with their labels
  clean STORE                      remove tmp folders left by writers that died (never a live one)
  merge STORE --into TARGET        copy every episode of STORE into TARGET (re-run: copies only the new)

A merge keeps each episode's info, parent id included, so augmented episodes of the same demos
(e.g. augment's ask-for-help run into a store of its own) fall into the same validation split.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import sys

from racer_real.cli import progress_bar
from racer_real.config import atomic_write_text
from racer_real.dataset.contact_sheet import render_contact_sheet
from racer_real.dataset.stats import store_stats
from racer_real.dataset.store import EpisodeStore, validate_episode
from racer_real.errors import DatasetError, RacerError

logger = logging.getLogger(__name__)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.dataset", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("store", help="episode store folder")
    common.add_argument("--json", metavar="PATH", help="write the machine-readable result here")
    common.add_argument("--seed", type=int, default=0, help="unused (nothing here is random); kept for the contract")
    sub = parser.add_subparsers(dest="command", required=True)
    v = sub.add_parser("validate", parents=[common], help="check every episode against the schema")
    v.add_argument("--no-images", action="store_true", help="skip decoding the PNGs (faster, checks metadata only)")
    sub.add_parser("stats", parents=[common], help="counts per task and transition type, language measures")
    s = sub.add_parser("show", parents=[common], help="render a contact sheet of one episode")
    s.add_argument("episode", help="episode id (episode_000012) or number (12)")
    s.add_argument("--out", required=True, metavar="PNG", help="output image")
    s.add_argument("--columns", type=int, default=4)
    sub.add_parser("clean", parents=[common], help="remove tmp folders of dead writers")
    m = sub.add_parser("merge", parents=[common], help="copy a store's episodes into another store")
    m.add_argument("--into", required=True, metavar="TARGET", help="the store that receives them (made when missing)")
    return parser


MERGED_KEY = "merged_from"  # episode meta of a merged copy: "<source store>::<episode id>"


def _merge(source: EpisodeStore, args) -> dict:
    target = EpisodeStore(args.into, create=True)
    if target.root.resolve() == source.root.resolve():
        raise DatasetError(f"merge: {args.into} is the source store itself; give another store to merge into")
    done = {target.load_document(i)["episode"].get("meta", {}).get(MERGED_KEY) for i in target.episode_ids()}
    ids = source.episode_ids()
    todo = [i for i in ids if f"{source.root.resolve()}::{i}" not in done]
    written = [target.import_episode(source, i, {MERGED_KEY: f"{source.root.resolve()}::{i}"})
               for i in progress_bar(todo, desc="merge", unit="ep", disable=len(todo) < 20)]
    print(f"merged {len(written)} episodes of {source.root} into {target.root} "
          f"({len(ids) - len(todo)} merged before); it holds {len(target)} now")
    return {"into": str(target.root), "merged": len(written), "merged_before": len(ids) - len(todo),
            "episodes_now": len(target)}


def _validate(store: EpisodeStore, args) -> tuple[int, dict]:
    invalid = {}
    ids = store.episode_ids()
    for episode_id in progress_bar(ids, desc="validate", unit="ep", disable=len(ids) < 20):
        problems = validate_episode(store, episode_id, check_images=not args.no_images)
        if problems:
            invalid[episode_id] = problems
            for problem in problems:
                print(f"INVALID {episode_id}: {problem}")
    tmp = [p.name for p in store.tmp_dirs()]
    if tmp:
        print(f"note: {len(tmp)} unfinished tmp folder(s), never read: {', '.join(tmp)}")
    print(f"{len(ids) - len(invalid)}/{len(ids)} episodes valid in {store.root}")
    return (1 if invalid else 0), {"episodes": len(ids), "valid": len(ids) - len(invalid), "invalid": invalid,
                                   "incomplete_tmp_folders": tmp}


def _print_stats(stats: dict) -> None:
    print(f"{stats['episodes']} episodes, {stats['steps']} steps in {stats['store']}"
          f" ({stats['augmented_episodes']} augmented)")
    print(f"{'task':<28}{'episodes':>9}{'steps':>8}")
    for task, n in stats["by_task"].items():
        print(f"{task:<28}{n:>9}{stats['steps_by_task'][task]:>8}")
    print(f"{'transition type':<28}{'steps':>9}")
    for kind, n in stats["by_transition_type"].items():
        print(f"{kind:<28}{n:>9}")
    for field, lang in stats.get("language", {}).items():
        print(f"language {field:<19} {lang['mean_words']:6.2f} words/instr, {lang['unique_words']} unique words, "
              f"{lang['annotated_steps']} steps")


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    result: dict = {"command": args.command, "store": args.store, "ok": False}
    rc = 1
    try:
        store = EpisodeStore(args.store)
        if args.command == "validate":
            rc, figures = _validate(store, args)
            result.update(figures)
        elif args.command == "stats":
            stats = store_stats(store)
            _print_stats(stats)
            result.update(stats)
            rc = 0
        elif args.command == "show":
            episode = store.load(store.resolve(args.episode))
            out = render_contact_sheet(episode, args.out, columns=args.columns)
            print(f"wrote {out} ({len(episode.steps)} keyframes of {episode.episode_id})")
            result.update({"episode": episode.episode_id, "out": str(out), "steps": len(episode.steps)})
            rc = 0
        elif args.command == "clean":
            stale = store.stale_tmp_dirs()
            for path in stale:
                shutil.rmtree(path)
                print(f"removed {path.name}")
            result["removed"] = [p.name for p in stale]
            rc = 0
        elif args.command == "merge":
            result.update(_merge(store, args))
            rc = 0
    except RacerError as e:
        print(f"error: {e}", file=sys.stderr)
        result["error"] = str(e)
    result["ok"] = rc == 0
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=2) + "\n")
    return rc


if __name__ == "__main__":
    sys.exit(main())
