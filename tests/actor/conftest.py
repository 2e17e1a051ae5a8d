import dataclasses

import pytest

from racer_real.actor.config import actor_preset
from racer_real.actor.language import MiniLMEncoder


@pytest.fixture(scope="session")
def minilm():
    return MiniLMEncoder()


@pytest.fixture
def ci_config():
    """The tiny preset shrunk further so a training step costs well under a second on 2 shared cores."""
    tiny = actor_preset("tiny")
    return dataclasses.replace(
        tiny, name="ci", image_size_px=32, patch_size_px=8, width=64, heads=4, per_view_layers=1, joint_layers=1,
        decoder_channels=8, max_points=2000,
        train=dataclasses.replace(tiny.train, steps=40, batch_size=4, warmup_steps=5, lr=2e-3, checkpoint_every=1000))
