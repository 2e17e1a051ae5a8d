"""Fixtures for the training tests; the data builders live in training_support.py."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from training_support import episode

from racer_real.dataset.store import EpisodeStore


@pytest.fixture(autouse=True)
def one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def store(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("store") / "sim"
    s = EpisodeStore(root, create=True)
    for i in range(6):
        s.write(episode(i, ("touch_cube", "grasp_cube")[i % 2]))
    return root
