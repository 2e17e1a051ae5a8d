"""Atomic writes replace files whole and follow the umask; progress bars keep log files readable."""

import os
import stat

from racer_real.config import atomic_write_text


def test_atomic_write_replaces_and_follows_the_umask(tmp_path):
    path = tmp_path / "card.md"
    atomic_write_text(path, "old")
    previous = os.umask(0o027)
    try:
        atomic_write_text(path, "new")
    finally:
        os.umask(previous)
    assert path.read_text() == "new"
    assert stat.S_IMODE(path.stat().st_mode) == 0o640  # not mkstemp's 0600
    assert [p.name for p in tmp_path.iterdir()] == ["card.md"]  # no temp file left behind


def test_progress_bars_into_a_log_file_redraw_rarely(tmp_path):
    from racer_real.cli import progress_bar

    with open(tmp_path / "log.txt", "w") as log:
        bar = progress_bar(range(1000), file=log, desc="work")
        assert bar.mininterval == 30.0  # not a terminal: at most one redraw per 30 s
        assert sum(1 for _ in bar) == 1000
    assert (tmp_path / "log.txt").read_text().count("work") <= 3  # start and end, not one line per item
