"""Fixtures for the supervisor tests; the episode builders live in supervisor_support.py."""

from __future__ import annotations

import pytest
import torch
from supervisor_support import make_episode

from racer_real.dataset.schema import Episode


@pytest.fixture(scope="session", autouse=True)
def one_torch_thread():
    """On the shared 2-core CI box two OpenMP threads spin against each other (15x slower steps)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def episodes() -> list[Episode]:
    kinds = [dict(), dict(perturb=True), dict(perturb=True, catastrophic=True)]
    return [make_episode(i, **kinds[i % 3], episode_id=f"episode_{i:06d}") for i in range(6)]
