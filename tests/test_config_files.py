"""Atomic writes: the result replaces the old file whole and is readable like any file the user writes."""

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
