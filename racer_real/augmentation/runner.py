"""`augment` over a whole store: worker processes (one station per task in each), resumable.

The main process lists the work, hands source episodes to `workers` processes through a queue
and keeps `OUT/augment_done.json` (source episode id -> counts), rewritten atomically after each
source, so a killed run resumes where it stopped. A source that was interrupted mid-way is redone
with the same random stream; its candidates already in OUT (by `meta.augmentation.key`) are not
written twice. Real episodes are checked and labelled in the main process (no rollouts).

`OUT/augment_run.json` holds what the random streams depend on (config, seed, scenario, camera
pose): a rerun with other settings into the same OUT is refused rather than skipping sources
that were done differently. Sources are known by episode id and the seed and task they were
recorded with, not by path, so a moved source store still resumes; another store's episode of
the same id is refused.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing as mp
import os
import queue
import time
from pathlib import Path

from racer_real.augmentation.config import AugmentConfig
from racer_real.augmentation.episode import META_KEY, augment_episode, is_expert_demo, recorded_in_twin
from racer_real.augmentation.real import check_and_label
from racer_real.cli import progress_bar
from racer_real.config import atomic_write_text, to_plain
from racer_real.dataset import EpisodeStore
from racer_real.errors import ConfigError

logger = logging.getLogger(__name__)

DONE_FILE, RUN_FILE = "augment_done.json", "augment_run.json"
_PREDICTOR = "--mistakes-from"  # the key of the loaded policy in a process's cache (no task has this name)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RunSettings:
    """What every worker needs to build its stations and open the stores (picklable)."""

    source: str
    out: str
    config: AugmentConfig
    seed: int = 0
    scenario: str | None = None
    camera_pose: tuple[float, ...] | None = None
    domain: str | None = None  # a station.domain preset to roll out in (None: the scenario's)
    mistakes_from: str | None = None  # a servable checkpoint whose own misses are candidates too (policy.py)


def _run_identity(settings: RunSettings) -> dict:
    """What the rollouts' random streams and scenes depend on, as JSON reads it back."""
    mistakes_from = str(Path(settings.mistakes_from).resolve()) if settings.mistakes_from else None
    return json.loads(json.dumps({"config": to_plain(settings.config), "seed": settings.seed,
                                  "scenario": settings.scenario, "camera_pose": settings.camera_pose,
                                  "domain": settings.domain, "mistakes_from": mistakes_from}))


def _check_run(out: EpisodeStore, settings: RunSettings) -> None:
    """Refuse to resume `out` with settings other than those it was augmented with."""
    path, identity = out.root / RUN_FILE, _run_identity(settings)
    if path.is_file():
        previous = json.loads(path.read_text())
        changed = [k for k in identity if previous.get(k) != identity[k]]
        if changed:
            raise ConfigError(f"{out.root} was augmented with another {' and '.join(changed)} ({RUN_FILE}); "
                              "augment into a new --out, or rerun with the settings it was made with")
    else:
        atomic_write_text(path, json.dumps({**identity, "source": str(Path(settings.source).resolve())}, indent=1))


def _load_done(out: EpisodeStore) -> dict:
    """Source episode id -> its summary (records of earlier versions were keyed `PATH::ID`)."""
    path = out.root / DONE_FILE
    done = json.loads(path.read_text()) if path.is_file() else {}
    return {key.rsplit("::", 1)[-1]: summary for key, summary in done.items()}


def _is_done(done: dict, episode) -> bool:
    """`episode` is among the sources done; an episode of the same id that is not the one done
    (another task or seed: another store's) is an error, not a skip."""
    summary = done.get(episode.episode_id)
    if summary is None:
        return False
    if summary.get("task", episode.task) != episode.task or summary.get("source_seed", episode.info.seed) \
            != episode.info.seed:
        raise ConfigError(f"{episode.episode_id} of this store is not the {episode.episode_id} already augmented "
                          f"into OUT (task {summary.get('task')}, seed {summary.get('source_seed')}): augment "
                          "another store into a new --out and merge the two with `python -m racer_real.dataset merge`")
    return True


def _existing_keys(out: EpisodeStore) -> dict[str, set[str]]:
    """parent episode id -> candidate keys already written (only read from episode.json files)."""
    keys: dict[str, set[str]] = {}
    for episode_id in out.episode_ids():
        meta = out.load_document(episode_id)["episode"].get("meta", {}).get(META_KEY)
        if meta and "key" in meta:
            keys.setdefault(meta["key"].split(":")[0], set()).add(meta["key"])
    return keys


def _work_one(settings: RunSettings, cache: dict, episode_id: str, keys: frozenset[str], report) -> dict:
    from racer_real.station import DrakeStation, load_scenario

    source, out = EpisodeStore(settings.source), EpisodeStore(settings.out)
    episode = source.load(episode_id)
    if episode.task not in cache:
        scenario = load_scenario(settings.scenario, camera_pose=settings.camera_pose, domain=settings.domain)
        cache[episode.task] = DrakeStation(scenario, task=episode.task, seed=settings.seed)
    if settings.mistakes_from and _PREDICTOR not in cache:
        from racer_real.augmentation.policy import load_predictor

        cache[_PREDICTOR] = load_predictor(settings.mistakes_from)
    return augment_episode(cache[episode.task], episode, out, settings.config, seed=settings.seed,
                           source_store=str(source.root.resolve()), existing_keys=keys,
                           on_rollout=lambda r: report(("rollout", r.outcome.value)),
                           predict=cache.get(_PREDICTOR))


def _worker(settings: RunSettings, jobs, results, parent_pid: int) -> None:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("drake").setLevel(logging.ERROR)
    if settings.mistakes_from:
        import torch

        torch.set_num_threads(1)  # one core per worker: the workers already use them all
    cache: dict = {}  # task -> DrakeStation (and the policy), built on first use, kept for the process's life

    def report(message) -> None:
        # A main process killed outright (SIGKILL) cannot stop us: an orphan that went on would
        # write episodes its rerun also writes. Checked at every rollout.
        if os.getppid() != parent_pid:
            raise SystemExit("augment's main process is gone")
        results.put(message)

    while os.getppid() == parent_pid and (job := jobs.get()) is not None:
        episode_id, keys = job
        try:
            results.put(("done", _work_one(settings, cache, episode_id, keys, report)))
        except Exception as e:  # reported to the main process, which records the source as failed
            results.put(("error", {"episode": episode_id, "error": f"{type(e).__name__}: {e}"}))


def _check_domains(episodes, domain: str, source: str) -> None:
    """Every demo to roll out was recorded in the twin's domain the rollouts run in: in another,
    the same actions would render other images."""
    for episode in episodes:
        if is_expert_demo(episode) and episode.info.domain.value != domain:
            raise ConfigError(f"{episode.episode_id} of {source} was recorded in the twin's "
                              f"{episode.info.domain.value!r} domain, and this augment rolls out in its {domain!r} "
                              f"domain: rerun with --domain {episode.info.domain.value} (a store of both domains: "
                              "augment each domain's demos into a store of their own)")


def augment_store(settings: RunSettings, workers: int, limit: int | None = None, progress: bool = True) -> dict:
    from racer_real.station import load_scenario

    source = EpisodeStore(settings.source)
    episodes = [source.load(episode_id) for episode_id in source.episode_ids()]
    _check_domains(episodes, load_scenario(settings.scenario, domain=settings.domain).domain.episode_label,
                   settings.source)
    if settings.mistakes_from:  # before OUT is made: a policy that cannot be asked fails every source
        from racer_real.augmentation.policy import check_instructions

        demo = next((e for e in episodes if is_expert_demo(e)), None)
        if demo is not None:
            check_instructions(demo, settings.mistakes_from)
    out = EpisodeStore(settings.out, create=True)
    _check_run(out, settings)
    done = _load_done(out)
    existing = _existing_keys(out)
    real, jobs, skipped = [], [], 0
    for episode in episodes:
        if _is_done(done, episode):
            skipped += 1
        elif not recorded_in_twin(episode):
            real.append(episode.episode_id)
        elif is_expert_demo(episode):
            jobs.append(episode.episode_id)
    jobs = jobs[:limit] if limit is not None else jobs
    started = time.time()
    summaries, errors = [], []

    def record(summary: dict) -> None:
        done[summary["episode"]] = summary
        atomic_write_text(out.root / DONE_FILE, json.dumps(done, indent=1))

    for episode_id in real:
        summary = check_and_label(source, episode_id)
        info = source.load(episode_id).info
        summary.update(task=info.task, source_seed=info.seed)
        if summary["ok"]:
            summaries.append(summary)
            record({**summary, "domain": "real"})
        else:
            errors.append(summary)  # not recorded as done: checked again once the operator fixed it

    bar = progress_bar(total=len(jobs), desc="augment", unit="ep", disable=not progress)
    outcomes: dict[str, int] = {}

    def handle(kind: str, payload) -> None:
        if kind == "rollout":
            outcomes[payload] = outcomes.get(payload, 0) + 1
            bar.set_postfix(tried=sum(outcomes.values()), kept=outcomes.get("success", 0),
                            catastrophic=outcomes.get("catastrophic", 0), refresh=False)
            return
        bar.update(1)
        if kind == "done":
            summaries.append(payload)
            record(payload)
        else:
            logger.error("augmenting %s failed: %s", payload["episode"], payload["error"])
            errors.append(payload)

    workers = max(1, min(workers, len(jobs)))
    if jobs and workers == 1:
        cache: dict = {}
        for episode_id in jobs:
            try:
                handle("done", _work_one(settings, cache, episode_id,
                                         frozenset(existing.get(episode_id, ())), lambda m: handle(*m)))
            except Exception as e:
                handle("error", {"episode": episode_id, "error": f"{type(e).__name__}: {e}"})
    elif jobs:
        ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no forked renderer or Drake state
        job_q, result_q = ctx.Queue(), ctx.Queue()
        for episode_id in jobs:
            job_q.put((episode_id, frozenset(existing.get(episode_id, ()))))
        for _ in range(workers):
            job_q.put(None)
        procs = [ctx.Process(target=_worker, args=(settings, job_q, result_q, os.getpid()), daemon=True)
                 for _ in range(workers)]
        for p in procs:
            p.start()
        finished = 0
        try:
            while finished < len(jobs):
                try:
                    kind, payload = result_q.get(timeout=5.0)
                except queue.Empty:
                    if not any(p.is_alive() for p in procs):
                        raise RuntimeError("every augment worker died; rerun with --workers 1 to see why") from None
                    continue
                handle(kind, payload)
                finished += kind != "rollout"
        except BaseException:  # Ctrl-C, SIGTERM or a failure: stop the rollouts now (a rerun redoes the rest)
            for p in procs:
                p.terminate()
            raise
        finally:
            for p in procs:
                p.join(timeout=10)
                if p.is_alive():
                    p.terminate()
    bar.close()
    return {"sources": len(jobs), "real_checked": len(real), "skipped_done": skipped,
            "wall_time_s": round(time.time() - started, 1), "workers": workers,
            "summaries": summaries, "errors": errors, "rollout_outcomes": outcomes}
