"""`python -m racer_real.augment` end to end on a recorded demo: episodes written, valid, resumable."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from racer_real import augment
from racer_real.augmentation.runner import DONE_FILE, _is_done, _load_done
from racer_real.dataset import EpisodeStore, validate_episode
from racer_real.errors import ConfigError


@pytest.mark.slow
def test_augment_store_is_parallel_valid_and_resumable(fruit_demo, tmp_path):
    source, demo = fruit_demo
    out_store, out = tmp_path / "aug", tmp_path / "aug.json"
    args = [str(source.root), "--out", str(out_store), "--candidates", "1", "--keep", "1", "--workers", "2",
            "--json", str(out), "--no-progress"]
    assert augment.main(args) == 0
    result = json.loads(out.read_text())
    [summary] = result["summaries"]
    assert summary["tried"] == 4 and result["by_task"]["pick_and_place_fruit"]["tried"] == 4
    store = EpisodeStore(out_store)
    assert len(store) == len(summary["written"]) == summary["kept"] + summary["catastrophic"]
    for episode in store:
        assert episode.info.parent_id == demo.episode_id
        assert validate_episode(store, episode.episode_id) == []
        assert episode.info.meta["augmentation"]["outcome"] in ("success", "catastrophic")
    assert augment.main(args) == 0  # a rerun finds the source done and writes nothing
    assert json.loads(out.read_text())["skipped_done"] == 1 and len(store) == len(summary["written"])
    moved = source.root.parent / "moved"
    source.root.rename(moved)
    try:  # sources are known by id, task and seed, not by path: a moved store still resumes
        assert augment.main([str(moved)] + args[1:]) == 0
        assert json.loads(out.read_text())["skipped_done"] == 1 and len(store) == len(summary["written"])
    finally:
        moved.rename(source.root)


def test_augment_refuses_to_resume_with_other_settings(fruit_demo, tmp_path, capsys):
    source, _ = fruit_demo
    args = [str(source.root), "--out", str(tmp_path / "aug"), "--limit", "0", "--keep", "1", "--no-progress"]
    assert augment.main(args + ["--candidates", "1"]) == 0
    assert augment.main(args + ["--candidates", "1"]) == 0  # the same settings resume
    capsys.readouterr()
    assert augment.main(args + ["--candidates", "2"]) == 2
    assert "augmented with another config" in capsys.readouterr().err
    assert augment.main(args + ["--candidates", "1", "--seed", "3"]) == 2
    assert "another seed" in capsys.readouterr().err


def test_a_done_source_is_known_by_id_task_and_seed(fruit_demo, tmp_path):
    _, demo = fruit_demo
    record = {"episode": demo.episode_id, "task": demo.task, "source_seed": demo.info.seed}
    assert not _is_done({}, demo) and _is_done({demo.episode_id: record}, demo)
    out = EpisodeStore(tmp_path / "aug", create=True)
    (out.root / DONE_FILE).write_text(json.dumps({f"/old/path::{demo.episode_id}": record}))  # an earlier version's
    assert _is_done(_load_done(out), demo)
    with pytest.raises(ConfigError, match="not the"):  # the same id in another store
        _is_done({demo.episode_id: {**record, "source_seed": demo.info.seed + 1}}, demo)


def _state_and_parent(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process from /proc (Linux), None when it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return fields[0], int(fields[1])


def _alive(pid: int) -> bool:
    info = _state_and_parent(pid)
    return info is not None and info[0] != "Z"


def _workers_of(pid: int) -> list[int]:
    """`pid`'s live multiprocessing children."""
    kids = [int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit()]
    return [k for k in kids if (info := _state_and_parent(k)) and info[1] == pid and info[0] != "Z"
            and b"spawn_main" in _read(Path(f"/proc/{k}/cmdline"))]


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError:
        return b""


def _wait_for(predicate, timeout_s: float):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if (value := predicate()):
            return value
        time.sleep(0.2)
    return predicate()


def _start_augment(demo, tmp_path, sources: int = 2, candidates: int = 1) -> tuple[subprocess.Popen, Path]:
    source = EpisodeStore(tmp_path / "demos", create=True)
    for _ in range(sources):  # two or more, so that two workers start
        source.write(demo)
    out = tmp_path / "result.json"
    command = [sys.executable, "-m", "racer_real.augment", str(source.root), "--out", str(tmp_path / "aug"),
               "--candidates", str(candidates), "--keep", "1", "--workers", "2", "--json", str(out), "--no-progress"]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL), out


def _both_workers(main: subprocess.Popen) -> list[int]:
    def both() -> list[int]:
        workers = _workers_of(main.pid)
        return workers if len(workers) == 2 else []

    workers = _wait_for(both, 60)
    assert len(workers) == 2, "augment did not start its two workers"
    return workers


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")
def test_terminated_augment_stops_its_workers(fruit_demo, tmp_path):
    # A killed augment whose workers went on would write episodes its rerun writes again.
    main, out = _start_augment(fruit_demo[1], tmp_path)
    try:
        workers = _both_workers(main)
        main.send_signal(signal.SIGTERM)
        assert main.wait(timeout=30) == 130
    finally:
        main.kill()
    assert json.loads(out.read_text())["error"] == "interrupted"
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 15), "augment's workers outlived it"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")
def test_orphaned_augment_workers_stop_at_their_next_rollout(fruit_demo, tmp_path):
    # SIGKILL leaves the main process no chance to stop them: they notice on their own. Eight
    # sources keep two workers busy for minutes; an orphan that went on would outlive the wait.
    main, _ = _start_augment(fruit_demo[1], tmp_path, sources=8, candidates=2)
    try:
        workers = _both_workers(main)
    finally:
        main.kill()
        main.wait()
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 30), "orphaned workers went on"
