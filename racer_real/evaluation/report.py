"""The evaluation's outputs: a Markdown table like the paper's (mean +/- std over seed groups), a bar
chart, and per-variant/per-task counts for the JSON."""

from __future__ import annotations

import io
from collections import defaultdict
from pathlib import Path

import numpy as np

from racer_real.config import atomic_write_bytes, atomic_write_text


def summarise(records: list[dict]) -> dict:
    """{variant: {task: {episodes, successes, rate_mean, rate_std, goal_change: {...}}, "average": ...}}"""
    by = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))  # variant -> task -> group -> [success]
    changes = defaultdict(lambda: defaultdict(list))
    interventions, motions = defaultdict(int), defaultdict(int)
    reach = defaultdict(lambda: defaultdict(int))  # variant -> the instructor's reach counts, summed
    help_counts = defaultdict(lambda: defaultdict(int))  # variant -> asked / justified / catastrophic episodes
    failed_at = defaultdict(lambda: defaultdict(int))  # variant -> failures by the gripper at the end
    for r in records:
        if not r["success"] and r.get("end_gripper_open") is not None:  # older records lack it
            failed_at[r["variant"]]["open" if r["end_gripper_open"] else "closed"] += 1
        asked, ruined = r.get("outcome") == "asked_for_help", r.get("catastrophe") is not None
        counts = help_counts[r["variant"]]
        counts["asked"] += asked
        counts["justified"] += asked and ruined
        counts["catastrophic"] += ruined
        for key, value in (r.get("reach") or {}).items():
            reach[r["variant"]][key] += int(value)
        interventions[r["variant"]] += int(r.get("interventions") or 0)
        motions[r["variant"]] += int(r.get("motions") or 0)
        by[r["variant"]][r["task"]][r["seed_group"]].append(bool(r["success"]))
        if r["goal_change"]:
            changes[r["variant"]][r["task"]].append(bool(r["success"]))
    summary = {}
    for variant, tasks in by.items():
        out, averages = {}, defaultdict(list)
        for task, groups in tasks.items():
            rates = [100.0 * np.mean(v) for _, v in sorted(groups.items())]
            for g, (_, v) in enumerate(sorted(groups.items())):
                averages[g].append(100.0 * np.mean(v))
            flat = [s for v in groups.values() for s in v]
            gc = changes[variant][task]
            out[task] = {"episodes": len(flat), "successes": int(sum(flat)), "rate_mean": float(np.mean(rates)),
                         "rate_std": float(np.std(rates)),
                         "goal_change": {"episodes": len(gc), "successes": int(sum(gc))}}
        group_avgs = [np.mean(v) for _, v in sorted(averages.items())]
        all_gc = [s for t in changes[variant].values() for s in t]
        out["average"] = {"rate_mean": float(np.mean(group_avgs)), "rate_std": float(np.std(group_avgs)),
                          "goal_change_rate": float(100.0 * np.mean(all_gc)) if all_gc else None,
                          # RACER+H: the share of executed steps whose instruction the scripted human gave
                          "intervention_rate": (float(100.0 * interventions[variant] / motions[variant])
                                                if interventions[variant] and motions[variant] else None),
                          # oracle / human: the share of motions that reached the expert keyframe they
                          # were told, on the first try and when asked again after a miss
                          "first_try_reach_rate": _rate(reach[variant], "first_reached", "first_tries"),
                          "retry_reach_rate": _rate(reach[variant], "retry_reached", "retries"),
                          "replans": reach[variant]["replans"],  # for items knocked away or dropped
                          # the supervisor's calls for help against the twin's ground truth at the end:
                          # how many were right (the scene was ruined) and how many ruined scenes got one
                          "help": dict(help_counts[variant]),
                          "help_precision": _rate(help_counts[variant], "justified", "asked"),
                          "help_recall": _rate(help_counts[variant], "justified", "catastrophic"),
                          # the failures by the gripper they ended with: open, stuck at an approach to
                          # grasp; closed, at a carry, a place or a press
                          "failed_gripper": dict(failed_at[variant]) if variant in failed_at else None}
        summary[variant] = out
    return summary


def _rate(counts: dict, part: str, whole: str) -> float | None:
    return float(100.0 * counts[part] / counts[whole]) if counts.get(whole) else None


def markdown_table(summary: dict, tasks: tuple[str, ...]) -> str:
    helped = any(row["average"].get("intervention_rate") is not None for row in summary.values())
    judged = any(row["average"].get("first_try_reach_rate") is not None for row in summary.values())
    help_seen = any(any((row["average"].get("help") or {}).values()) for row in summary.values())
    stalls = any(row["average"].get("failed_gripper") for row in summary.values())
    header = ("| variant | " + " | ".join(tasks) + " | average | goal change |" + (" interventions |" if helped else "")
              + (" keyframe reached: first try / after a miss |" if judged else "")
              + (" asked for help: right / asked (ruined scenes) |" if help_seen else "")
              + (" failed with the gripper open / closed |" if stalls else ""))
    lines = [header, "|" + "---|" * (len(tasks) + 3 + helped + judged + help_seen + stalls)]
    for variant, row in summary.items():
        cells = []
        for task in tasks:
            t = row.get(task)
            cells.append("–" if t is None else f"{t['rate_mean']:.1f} ± {t['rate_std']:.1f} ({t['successes']}/{t['episodes']})")
        avg = row["average"]
        gc = "–" if avg["goal_change_rate"] is None else f"{avg['goal_change_rate']:.1f}"
        line = f"| {variant} | " + " | ".join(cells) + f" | {avg['rate_mean']:.1f} ± {avg['rate_std']:.1f} | {gc} |"
        if helped:
            rate = avg.get("intervention_rate")
            line += " – |" if rate is None else f" {rate:.1f}% |"
        if judged:
            first, retry = (avg.get("first_try_reach_rate"), avg.get("retry_reach_rate"))
            line += f" {_percent(first)} / {_percent(retry)} |"
        if help_seen:
            counts = avg.get("help") or {}
            line += (f" {counts.get('justified', 0)} / {counts.get('asked', 0)}"
                     f" ({counts.get('catastrophic', 0)}) |")
        if stalls:
            failed = avg.get("failed_gripper") or {}
            line += f" {failed.get('open', 0)} / {failed.get('closed', 0)} |"
        lines.append(line)
    return "\n".join(lines) + "\n"


def _percent(rate: float | None) -> str:
    return "–" if rate is None else f"{rate:.0f}%"


def bar_chart(summary: dict, tasks: tuple[str, ...], out: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = list(summary)
    columns = list(tasks) + ["average"]
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(columns)), 4))
    width = 0.8 / max(1, len(variants))
    for i, variant in enumerate(variants):
        means = [summary[variant].get(c, {}).get("rate_mean", 0.0) for c in columns]
        stds = [summary[variant].get(c, {}).get("rate_std", 0.0) for c in columns]
        ax.bar(np.arange(len(columns)) + i * width, means, width, yerr=stds, capsize=3, label=variant)
    ax.set_xticks(np.arange(len(columns)) + width * (len(variants) - 1) / 2)
    ax.set_xticklabels([c.replace("_", "\n") for c in columns], fontsize=8)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    atomic_write_bytes(out, buffer.getvalue())
    return out


def write_table(summary: dict, tasks: tuple[str, ...], out: Path, preamble: str) -> Path:
    atomic_write_text(out, preamble + "\n\n" + markdown_table(summary, tasks))
    return out
