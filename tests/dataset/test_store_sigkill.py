"""A writer killed with SIGKILL loses at most the episode in progress; a resumed writer goes on numbering."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import dataset_synth
from racer_real.dataset import Episode, EpisodeStore, validate_episode
from racer_real.dataset.__main__ import main as dataset_main

CHILD = Path(__file__).with_name("writer_child.py")


def _spawn(store: Path, seed: int, *pause: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(CHILD), str(store), str(seed), *map(str, pause)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def _kill(child: subprocess.Popen) -> None:
    child.send_signal(signal.SIGKILL)
    assert child.wait(timeout=30) == -signal.SIGKILL


def _check_store(store_path: Path) -> EpisodeStore:
    store = EpisodeStore(store_path)
    for episode_id in store.episode_ids():
        assert validate_episode(store, episode_id) == [], episode_id
        assert len(store.load(episode_id).steps) == 4  # never a half-written episode
    return store


def test_sigkill_mid_episode_then_resume(tmp_path):
    path = tmp_path / "store"
    child = _spawn(path, 0, 2, 2)  # block after 2 of 4 steps of the third episode
    lines = []
    for line in child.stdout:
        lines.append(line.strip())
        if line.strip() == "step 2 2":
            break
    assert lines.count("committed episode_000000") == 1 and "committed episode_000001" in lines
    _kill(child)

    store = _check_store(path)
    assert store.episode_ids() == ["episode_000000", "episode_000001"]  # the partial third is not listed
    (tmp,) = store.tmp_dirs()
    assert sorted(p.name for p in tmp.iterdir()) == ["0000_depth.png", "0000_rgb.png", "0001_depth.png",
                                                     "0001_rgb.png"]
    assert store.stale_tmp_dirs() == [tmp]
    assert dataset_main(["validate", str(path)]) == 0  # tmp folders are noted, never validated as episodes

    rng = np.random.default_rng(1)
    assert store.write(Episode(info=dataset_synth.info(), steps=dataset_synth.steps(rng, 4))) == "episode_000002"
    assert dataset_main(["clean", str(path)]) == 0 and store.tmp_dirs() == []
    assert len(_check_store(path).episode_ids()) == 3


def test_sigkill_at_random_moments(tmp_path):
    """Kills land anywhere (inside add_step, commit or between episodes): the invariants hold each time."""
    path = tmp_path / "store"
    rng = np.random.default_rng(2)
    count = 0
    for seed in range(3):
        child = _spawn(path, seed)
        assert child.stdout.readline().startswith("step")  # it is running
        time.sleep(float(rng.uniform(0.05, 0.4)))
        _kill(child)
        ids = _check_store(path).episode_ids()
        assert ids == [f"episode_{i:06d}" for i in range(len(ids))]  # each run continued the numbering
        assert len(ids) >= count
        count = len(ids)
        assert len(EpisodeStore(path).tmp_dirs()) <= seed + 1  # at most one partial episode per kill
