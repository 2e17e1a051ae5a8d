"""Counts and language-richness figures of a store (what `dataset stats` prints)."""

from __future__ import annotations

import collections
import re
import statistics

from racer_real.dataset.schema import Instructions, TransitionType
from racer_real.dataset.store import EpisodeStore

_WORD = re.compile(r"[a-z0-9]+(?:'[a-z]+)?")
LANGUAGE_FIELDS = tuple(Instructions.__dataclass_fields__)


def words(text: str) -> list[str]:
    return _WORD.findall(text.lower())


def language_stats(texts: list[str]) -> dict:
    """Richness of one instruction field over the steps that have it (the paper's Table measures)."""
    lengths = [len(words(t)) for t in texts]
    vocabulary = collections.Counter(w for t in texts for w in words(t))
    return {"annotated_steps": len(texts), "mean_words": statistics.fmean(lengths),
            "median_words": statistics.median(lengths), "max_words": max(lengths),
            "unique_words": len(vocabulary), "distinct_instructions": len(set(texts)),
            "type_token_ratio": len(vocabulary) / max(1, sum(lengths))}


def store_stats(store: EpisodeStore) -> dict:
    by_task: collections.Counter = collections.Counter()
    steps_by_task: collections.Counter = collections.Counter()
    by_type = {t.value: 0 for t in TransitionType}
    by_domain: collections.Counter = collections.Counter()
    texts: dict[str, list[str]] = {f: [] for f in LANGUAGE_FIELDS}
    n_steps = augmented = 0
    for episode in store:  # images are never decoded here
        by_task[episode.task] += 1
        by_domain[episode.info.domain.value] += 1
        augmented += episode.info.parent_id is not None
        for step in episode.steps:
            n_steps += 1
            steps_by_task[episode.task] += 1
            by_type[step.transition_type.value] += 1
            for field in LANGUAGE_FIELDS:
                if text := getattr(step.instructions, field).strip():
                    texts[field].append(text)
    result = {"store": str(store.root), "episodes": sum(by_task.values()), "steps": n_steps,
              "by_task": dict(sorted(by_task.items())), "steps_by_task": dict(sorted(steps_by_task.items())),
              "by_transition_type": by_type, "by_domain": dict(sorted(by_domain.items())),
              "augmented_episodes": augmented, "incomplete_tmp_folders": len(store.tmp_dirs())}
    language = {field: language_stats(t) for field, t in texts.items() if t}
    if language:
        result["language"] = language
    return result
