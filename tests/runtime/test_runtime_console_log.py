"""Operator console parsing and reading, and the crash-safe episode log and its replay."""

import os
import time

import imageio.v3 as iio
import numpy as np
import pytest

from racer_real.errors import ConfigError, DatasetError
from racer_real.runtime import CommandKind, EpisodeLog, ScriptedConsole, StdinConsole, parse_command, read_events, replay


def test_parse_command():
    assert parse_command("  ") is None
    assert parse_command("pause").kind is CommandKind.PAUSE
    assert parse_command("ABORT").kind is CommandKind.ABORT
    goal = parse_command("goal No, I changed my mind, open the middle drawer instead.")
    assert goal.kind is CommandKind.GOAL and goal.text.startswith("No, I changed")
    override = parse_command("move a little to the left")
    assert override.kind is CommandKind.INSTRUCTION and override.text == "move a little to the left"
    assert parse_command("pause the music").kind is CommandKind.INSTRUCTION
    with pytest.raises(ConfigError, match="needs the new goal"):
        parse_command("goal")


def test_scripted_console_from_file(tmp_path):
    path = tmp_path / "script.txt"
    path.write_text("# operator\n0 pause\n0 resume\n2 goal put the lemon in the blue bowl\n")
    console = ScriptedConsole.from_file(path)
    assert [c.kind for c in console.poll(0)] == [CommandKind.PAUSE, CommandKind.RESUME]
    assert console.poll(1) == []
    assert console.poll(5)[0].text == "put the lemon in the blue bowl"
    path.write_text("two pause\n")
    with pytest.raises(ConfigError, match="STEP COMMAND"):
        ScriptedConsole.from_file(path)


def test_stdin_console_never_blocks():
    read_fd, write_fd = os.pipe()
    with os.fdopen(read_fd) as stream:
        console = StdinConsole(stream)
        t0 = time.perf_counter()
        assert console.poll(0) == []
        assert time.perf_counter() - t0 < 0.05
        os.write(write_fd, b"goal put the apple in the green tray\npause\n")
        os.close(write_fd)
        deadline = time.monotonic() + 5
        commands = []
        while len(commands) < 2 and time.monotonic() < deadline:
            commands += console.poll(0)
            time.sleep(0.01)
    assert [c.kind for c in commands] == [CommandKind.GOAL, CommandKind.PAUSE]


def _write_log(tmp_path, steps=3):
    rng = np.random.default_rng(0)
    with EpisodeLog(tmp_path, "task", "abcdef123") as log:
        log.event("start", goal="put the apple in the bowl")
        for i in range(steps):
            images = log.images(f"{i:04d}", rng.integers(0, 255, (48, 64, 3), dtype=np.uint8),
                                rng.uniform(0.3, 2, (48, 64)).astype(np.float32))
            log.event("step", index=i, goal="put the apple in the bowl", instruction=f"move {i}",
                      operator_instruction=None, motion={"status": "reached"}, timings_ms={"step_ms": 10.0},
                      images=images, waypoint=np.arange(9.0))
    return log.folder


def test_log_survives_a_torn_last_line_and_replays(tmp_path):
    folder = _write_log(tmp_path)
    with open(folder / "events.jsonl", "a") as f:
        f.write('{"type": "step", "index": 3, "go')  # the writer was killed mid-line
    events = read_events(folder)
    assert [e["type"] for e in events] == ["start", "step", "step", "step"]
    assert events[1]["waypoint"] == list(np.arange(9.0))
    gif = replay(folder, tmp_path / "video.gif")
    frames = iio.imread(gif)
    assert frames.shape[0] == 3 and frames.shape[2] == 64 and frames.shape[1] > 48  # caption band below
    mp4 = replay(folder, tmp_path / "video.mp4")
    assert mp4.stat().st_size > 1000
    with pytest.raises(DatasetError, match="not an episode log"):
        read_events(tmp_path)


def test_episodes_started_in_the_same_second_get_their_own_folders(tmp_path):
    # Parallel evaluation workers start episodes of one variant within a second; their ids share
    # a long prefix ("VARIANT|sim|oracle|task|0|1" and "...|0|2").
    with EpisodeLog(tmp_path, "task", "RACER-sim-oracle-task-0-1") as a, \
            EpisodeLog(tmp_path, "task", "RACER-sim-oracle-task-0-2") as b, \
            EpisodeLog(tmp_path, "task", "RACER-sim-oracle-task-0-2") as c:
        folders = {a.folder, b.folder, c.folder}
    assert len(folders) == 3 and all(f.is_dir() for f in folders)
    assert b.folder.name.endswith("0-2") and c.folder.name.endswith("0-2_1")
