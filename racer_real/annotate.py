"""`python -m racer_real.annotate STORE [--backend template|llm]`: language labels for every step.

    python -m racer_real.annotate data/sim_aug --json annotate.json
    RACER_LLM_URL=http://127.0.0.1:8000/v1 RACER_LLM_MODEL=llama3 python -m racer_real.annotate data/sim_aug --backend llm

Fills `heuristic`, `simple`, `rich` and `rich_no_failure_analysis` of every step. The default
`template` backend works offline; `llm` asks any OpenAI-compatible chat-completions endpoint
(RACER_LLM_URL, RACER_LLM_MODEL, RACER_LLM_API_KEY) and caches every reply on disk, so a rerun
sends nothing. Already annotated episodes are skipped unless --overwrite. Prints the language
richness table (simple vs rich, as in the paper). Details: docs/augment_annotate.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from racer_real.annotation.context import step_contexts
from racer_real.annotation.richness import format_table, richness
from racer_real.annotation.scene_file import scene_objects_of
from racer_real.annotation.template import annotate_template
from racer_real.cli import add_common_args, run_command, progress_bar
from racer_real.dataset import EpisodeStore
from racer_real.dataset.stats import LANGUAGE_FIELDS
from racer_real.errors import DatasetError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.annotate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store", type=Path, help="episode store to annotate in place")
    parser.add_argument("--backend", choices=("template", "llm"), default="template")
    parser.add_argument("--overwrite", action="store_true", help="annotate episodes that already have labels too")
    parser.add_argument("--cache", type=Path, help="LLM reply cache folder (default STORE/.llm_cache)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_common_args(parser, station=False)
    return parser


def _annotated(episode) -> bool:
    return all(getattr(s.instructions, f).strip() for s in episode.steps for f in LANGUAGE_FIELDS)


def _run(args) -> dict:
    store = EpisodeStore(args.store)
    llm = None
    if args.backend == "llm":
        from racer_real.annotation.llm import LLMAnnotator, LLMConfig

        llm = LLMAnnotator(LLMConfig.from_env(), cache_dir=args.cache or store.root / ".llm_cache")
    done = skipped = 0
    problems: dict[str, str] = {}
    ids = store.episode_ids()
    for episode_id in progress_bar(ids, desc=f"annotate ({args.backend})", unit="ep", disable=args.no_progress):
        episode = store.load(episode_id)
        if not args.overwrite and _annotated(episode):
            skipped += 1
            continue
        try:
            objects = scene_objects_of(store, episode)
            if episode.info.domain.value == "real" and not objects:
                raise DatasetError(f"{episode_id} is a real episode without scene objects: write "
                                   f"{store.root / episode_id / 'scene.yaml'} (docs/augment_annotate.md)")
            contexts = step_contexts(episode, objects)
            labels = annotate_template(contexts, objects, seed=args.seed, episode_key=episode_id)
            if llm is not None:
                labels = llm.annotate(episode, contexts, objects, fallback=labels)
        except DatasetError as e:
            problems[episode_id] = str(e)
            continue
        store.update_annotations(episode_id, labels)
        done += 1
    report = richness(store)
    print(format_table(report))
    for episode_id, problem in problems.items():
        print(f"error: {problem}", file=sys.stderr)
    result = {"backend": args.backend, "annotated": done, "skipped": skipped, "problems": problems,
              "richness": report, "ok": not problems}
    if llm is not None:
        result["llm"] = llm.counters()
        print(f"llm: {llm.counters()}")
    return result


def main(argv=None) -> int:
    return run_command("annotate", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
