"""The one place that decides how many intra-op threads torch uses while training or serving.

On this 2-core machine shared with other jobs, OpenMP threads spin-wait on each other: one thread
ran the tiny supervisor's step 15x faster than two, and the tiny actor's about as fast (see
docs/training.md). Recipes say `torch_threads: 1` for the CPU and `0` (torch's default) for GPUs.
"""

from __future__ import annotations

import contextlib
import logging

import torch

logger = logging.getLogger(__name__)


@contextlib.contextmanager
def torch_threads(n: int):
    """Run the block with `n` torch threads (0 keeps the current setting), then restore it."""
    if n < 0:
        raise ValueError(f"torch thread count must be >= 0 (0 = torch's default), got {n}")
    before = torch.get_num_threads()
    if n:
        torch.set_num_threads(n)
        logger.debug("torch threads %d -> %d", before, n)
    try:
        yield
    finally:
        torch.set_num_threads(before)
