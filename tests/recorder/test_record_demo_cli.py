"""`python -m racer_real.record_demo`: SIGKILL mid-episode and resume, and clear errors on bad input."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from racer_real.dataset import EpisodeStore, validate_episode
from racer_real.dataset.__main__ import main as dataset_main
from racer_real.record_demo import main

from recorder_support import SEED, TASK

ARGS = ["--sim", "--task", TASK, "--demos", "1", "--perturbations", "1", "--seed", str(SEED)]


def _wait_for_partial_rollout(proc: subprocess.Popen, store: Path, timeout_s: float = 300) -> None:
    """Until the demo is committed and the rollout after it has images on disk but is not committed."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        assert proc.poll() is None, "the recorder ended before it could be killed"
        tmp = [p for p in store.glob(".tmp-episode-*") if len(list(p.glob("*.png"))) >= 2]
        if (store / "episode_000000").is_dir() and tmp and not (store / "episode_000001").exists():
            return
        time.sleep(0.05)
    raise AssertionError("no partial rollout appeared in time")


def test_sigkill_mid_episode_then_resume(tmp_path, recorded_store):
    store_path = tmp_path / "store"
    proc = subprocess.Popen([sys.executable, "-m", "racer_real.record_demo", *ARGS, "--out", str(store_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=Path(__file__).parents[2])
    try:
        _wait_for_partial_rollout(proc, store_path)
    finally:
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL

    store = EpisodeStore(store_path)
    assert store.episode_ids() == ["episode_000000"]  # the partial rollout is not listed
    assert len(store.tmp_dirs()) == 1 and validate_episode(store, "episode_000000") == []
    assert dataset_main(["validate", str(store_path)]) == 0

    out = tmp_path / "resume.json"
    assert main([*ARGS, "--out", str(store_path), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["tasks"][TASK]["written"] == {"demos": 0, "perturbation_episodes": 1}  # the demo is not redone
    assert store.episode_ids() == ["episode_000000", "episode_000001"]  # numbering goes on
    assert store.load(1).info.parent_id == "episode_000000"
    assert dataset_main(["validate", str(store_path)]) == 0 and dataset_main(["clean", str(store_path)]) == 0

    # deterministic per (seed, task, demo): the killed-and-resumed store holds what one run records
    reference, demo_id = recorded_store
    for mine, theirs in zip(store, reference):
        assert [s.transition_type for s in mine.steps] == [s.transition_type for s in theirs.steps]
        for a, b in zip(mine.steps, theirs.steps):
            if a.action is not None:
                np.testing.assert_array_equal(a.action.to_array(), b.action.to_array())
            np.testing.assert_allclose(a.joint_positions, b.joint_positions, atol=1e-6)


def test_variation_gives_the_same_scene_another_goal(tmp_path, recorded_store):
    reference, demo_id = recorded_store
    theirs = reference.load(demo_id).info
    variation = (theirs.variation + 1) % 6  # the fruit task's 3 fruits x 2 containers
    store_path = tmp_path / "store"
    argv = ["--sim", "--task", TASK, "--demos", "1", "--perturbations", "0", "--seed", str(SEED)]
    assert main([*argv, "--variation", str(variation), "--out", str(store_path)]) == 0
    mine = EpisodeStore(store_path).load(0).info
    assert mine.variation == variation and mine.goal != theirs.goal
    assert mine.seed == theirs.seed and mine.scene_objects == theirs.scene_objects  # the same layout


def _error(capsys, argv) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err


def test_unknown_task_names_the_closest(tmp_path, capsys):
    err = _error(capsys, ["--sim", "--task", "open_drawr", "--out", str(tmp_path / "s")])
    assert "unknown task 'open_drawr'" in err and "open_drawer" in err
    assert not (tmp_path / "s").exists()


def test_store_from_a_newer_schema_is_refused(tmp_path, capsys):
    store = tmp_path / "s"
    store.mkdir()
    (store / "store.json").write_text(json.dumps({"format": "racer_real.episode_store", "schema_version": 99}))
    err = _error(capsys, ["--sim", "--task", TASK, "--demos", "1", "--out", str(store)])
    assert "schema version 99" in err and "upgrade racer_real" in err


def test_real_camera_without_calibration_is_refused_before_connecting(tmp_path, capsys):
    out = tmp_path / "r.json"
    err = _error(capsys, ["--robot-ip", "127.0.0.9", "--camera-serial", "0123", "--task", TASK,
                          "--calibration-dir", str(tmp_path / "cal"), "--out", str(tmp_path / "s"),
                          "--json", str(out)])
    assert f"no calibration at {tmp_path / 'cal' / '0123.yaml'}" in err and "racer_real.calibrate" in err
    assert json.loads(out.read_text())["error_type"] == "CalibrationError"


def test_variation_out_of_range_is_refused_before_recording(tmp_path, capsys):
    err = _error(capsys, ["--sim", "--task", "all", "--variation", "6", "--out", str(tmp_path / "s")])
    assert "--variation 6: task open_drawer has variations 0..2" in err  # the drawer has 3; the others more
    assert not (tmp_path / "s" / "episode_000000").exists()


def test_sim_and_real_at_once_or_several_real_tasks_are_refused(tmp_path, capsys):
    assert "not both" in _error(capsys, ["--sim", "--robot-ip", "127.0.0.9", "--out", str(tmp_path / "s")])
    assert "one task at a time" in _error(capsys, ["--robot-ip", "127.0.0.9", "--camera-serial", "1",
                                                   "--task", "all", "--out", str(tmp_path / "s")])
