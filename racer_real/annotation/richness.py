"""Language richness of a store's instructions, laid out like the paper's Table (simple vs rich)."""

from __future__ import annotations

from racer_real.dataset import EpisodeStore
from racer_real.dataset.stats import LANGUAGE_FIELDS, language_stats

PAPER_MEAN_WORDS = {"simple": 4.38, "rich": 18.28}  # RACER's Table: average instruction length in words


def richness(store: EpisodeStore) -> dict:
    """field -> mean/median/max words, unique words, distinct instructions, type-token ratio."""
    texts: dict[str, list[str]] = {f: [] for f in LANGUAGE_FIELDS}
    for episode in store:
        for step in episode.steps:
            for field in LANGUAGE_FIELDS:
                if text := getattr(step.instructions, field).strip():
                    texts[field].append(text)
    return {field: {**language_stats(t), "paper_mean_words": PAPER_MEAN_WORDS.get(field)}
            for field, t in texts.items() if t}


def format_table(report: dict) -> str:
    lines = [f"{'field':<26}{'mean words':>11}{'paper':>7}{'median':>7}{'max':>5}{'unique words':>13}"
             f"{'distinct':>9}{'TTR':>7}"]
    for field, r in report.items():
        paper = f"{r['paper_mean_words']:.2f}" if r["paper_mean_words"] is not None else "-"
        lines.append(f"{field:<26}{r['mean_words']:>11.2f}{paper:>7}{r['median_words']:>7.1f}{r['max_words']:>5}"
                     f"{r['unique_words']:>13}{r['distinct_instructions']:>9}{r['type_token_ratio']:>7.3f}")
    return "\n".join(lines)
